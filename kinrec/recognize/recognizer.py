"""Segment a frame, describe each object and name it with one registered pipeline."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from kinrec.db.views import ModelViews
from kinrec.errors import InputError
from kinrec.frame import Frame
from kinrec.recognize.config import DescribeConfig
from kinrec.recognize.description import describe_points
from kinrec.recognize.detection import Detection
from kinrec.recognize.registry import Pipeline, SceneContext, get_method
from kinrec.recognize.verification import SceneDepth
from kinrec.segment.types import SceneObject, Segmentation


@dataclass
class RecognitionResult:
    """Detections of one frame (one per segmented object), the segmentation used, timings (ms)."""

    detections: list[Detection]
    segmentation: Segmentation | None
    ms: dict[str, float] = field(default_factory=dict)


class Recognizer:
    """Segments a frame, describes each object and names it with one pipeline."""

    def __init__(self, method: str, models: ModelViews, config: Any = None,
                 describe: DescribeConfig | None = None, segment_method: str = "auto",
                 segment_config: object | None = None) -> None:
        spec = get_method(method)
        if len(models) == 0:
            raise InputError("the model database has no views")
        if config is not None and not isinstance(config, spec.config):
            raise TypeError(f"--method {method} takes a {spec.config.__name__}, not {type(config).__name__}")
        spec.check_models(models)
        self.method = method
        self.describe_cfg = describe or DescribeConfig()
        self.descriptor_keys = spec.query_descriptors(models)  # a query computes only what the method reads
        self.pipeline: Pipeline = spec.pipeline(models, config or spec.config(), self.describe_cfg)
        self.segment_method = segment_method
        self.segment_config = segment_config

    def recognize(self, frame: Frame, *, segmentation: Segmentation | None = None,
                  segment: bool = True) -> RecognitionResult:
        """Name every object of ``frame``.

        segmentation: use these objects (e.g. ground-truth masks); segment=False: the whole frame is
        one object (a pre-segmented view).
        """
        ms: dict[str, float] = {}
        t_all = time.perf_counter()
        if segmentation is None and segment:
            from kinrec.segment import segment as run_segment

            t0 = time.perf_counter()
            segmentation = run_segment(frame, method=self.segment_method, config=self.segment_config)
            ms["segment"] = (time.perf_counter() - t0) * 1e3
        if segmentation is not None:
            objects = segmentation.objects
            tables = [segmentation.tables[o.table].coefficients if o.table is not None and segmentation.tables
                   else None for o in objects]
        else:
            finite = frame.finite_mask
            idx = np.flatnonzero(finite)
            pts = frame.points[idx]
            objects = [SceneObject(index=0, indices=idx, points=pts,
                                   colors=None if frame.colors is None else frame.colors[idx],
                                   centroid=pts.astype(np.float64).mean(axis=0), size=np.zeros(3))]
            tables = [None]
        t0 = time.perf_counter()
        described, kept = [], []
        for obj, table in zip(objects, tables):
            try:
                d = describe_points(obj.points, obj.colors, table=table, config=self.describe_cfg,
                                    frame=frame, mask=obj.mask, keys=self.descriptor_keys)
            except InputError:
                continue  # too few points to describe: not an object we can name
            d.object = obj
            described.append(d)
            kept.append(obj)
        ms["describe"] = (time.perf_counter() - t0) * 1e3
        t0 = time.perf_counter()
        depth = None
        if frame.shape is not None and frame.intrinsics is not None:
            k = frame.intrinsics
            depth = SceneDepth(frame.points[:, 2].reshape(frame.shape), k.fx, k.fy, k.cx, k.cy)
        dets = self.pipeline.recognize(described, SceneContext(frame=frame, depth=depth))
        ms["recognize"] = (time.perf_counter() - t0) * 1e3
        for det, obj in zip(dets, kept):
            det.index = obj.index
            det.indices, det.mask, det.bbox = obj.indices, obj.mask, obj.bbox
        ms["total"] = (time.perf_counter() - t_all) * 1e3
        return RecognitionResult(detections=dets, segmentation=segmentation, ms=ms)


def make_recognizer(method: str, models: ModelViews, config: Any = None, **kwargs: object) -> Recognizer:
    """A ``Recognizer`` for a registered ``method`` (``method_names()``) over ``models``."""
    return Recognizer(method, models, config, **kwargs)  # type: ignore[arg-type]
