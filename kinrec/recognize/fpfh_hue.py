"""The FPFH+hue pipeline (RoboCup@Home thesis): a 255-bin feature (the 135 f1-f3 bins of the VFH
and a 120-bin saturation-weighted hue histogram), chi-square kNN, and an unknown-object threshold."""

from __future__ import annotations

import time

import numpy as np

from kinrec.db.index import index_of
from kinrec.db.views import ModelViews
from kinrec.recognize.calibration import calibrate_fpfh_hue
from kinrec.recognize.config import DescribeConfig, FpfhHueConfig
from kinrec.recognize.description import ObjectDescription
from kinrec.recognize.detection import UNKNOWN, Detection, Hypothesis
from kinrec.recognize.knn import nearest_views
from kinrec.recognize.registry import Method, SceneContext, register


class FpfhHuePipeline:
    """Name each object by its nearest training view under chi-square on the 255-bin feature."""

    def __init__(self, models: ModelViews, config: FpfhHueConfig | None = None,
                 describe: DescribeConfig | None = None) -> None:
        self.models = models
        self.cfg = config or FpfhHueConfig()
        self.matrix = models.descriptors["fpfh_hue"]
        self.index = index_of(models, "fpfh_hue")  # approximate kNN above IndexConfig.min_views views
        self.threshold = (self.cfg.unknown_distance if self.cfg.unknown_distance is not None
                          else models.stats.get("fpfh_hue_unknown", float("inf")))

    def recognize(self, objects: list[ObjectDescription], scene: SceneContext | None = None) -> list[Detection]:
        """One ``Detection`` per object; ``scene`` is unused (only the objects' features count)."""
        m = self.models
        dets = []
        for i, obj in enumerate(objects):
            t0 = time.perf_counter()
            order, dists = nearest_views(obj.descriptors["fpfh_hue"], self.matrix, self.index, m.view_ids,
                                         self.cfg.k)
            hyps, seen = [], set()
            for v, d in zip(order, dists):
                if m.names[v] in seen:
                    continue
                seen.add(m.names[v])
                hyps.append(Hypothesis(name=str(m.names[v]), category=str(m.categories[v]),
                                       color=str(m.colors[v]), view_id=int(v), distance=float(d)))
                if len(hyps) >= max(self.cfg.k, 1):
                    break
            best = hyps[0] if hyps else None
            dist = best.distance if best else float("inf")
            # Confidence: 1 at distance 0, 0.5 at the unknown threshold (or the thesis's ~50).
            scale = self.threshold if np.isfinite(self.threshold) else 50.0
            det = Detection(index=i, name=UNKNOWN, distance=dist, confidence=float(scale / (scale + dist)),
                            centroid=obj.centroid, size=obj.size, hypotheses=hyps,
                            ms={"knn": (time.perf_counter() - t0) * 1e3})
            if best is not None and dist <= self.threshold:
                det.accept(best)
            dets.append(det)
        return dets


register(Method(
    name="fpfh-hue", pipeline=FpfhHuePipeline, config=FpfhHueConfig, table="fpfh_hue",
    descriptors=("fpfh_hue",), calibrate=calibrate_fpfh_hue,
    summary="255-bin FPFH+hue chi-square kNN with an unknown-object threshold (RoboCup@Home thesis)"))
