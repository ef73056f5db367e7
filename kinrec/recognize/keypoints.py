"""The 2D keypoint pipelines (Neves et al.): ``sift`` and ``orb`` (the patent-free stand-in for the
paper's SURF). Each object's grey region of interest (blanked outside its mask) gives keypoints and
descriptors; each database view is matched with Lowe's ratio test, and the view whose RANSAC
homography keeps the most inliers names the object, unless it keeps fewer than ``min_inliers``.

The database stores each view's keypoints under ``sift`` / ``orb`` as one fixed-length row
(``kinrec.features._keypoints.pack_keypoints``: count, positions, descriptors, zero-padded to
``CAPACITY`` keypoints), so the (V, D) descriptor store holds them without a schema change.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from kinrec.db.views import ModelViews
from kinrec.features._keypoints import (
    MIN_MATCHES,
    RANSAC_PX,
    RATIO,
    KeypointKind,
    detect_keypoints,
    homography_inliers,
    pack_keypoints,
    ratio_matches,
    unpack_keypoints,
)
from kinrec.recognize.config import DescribeConfig
from kinrec.recognize.description import DescriptorInput, ObjectDescription, register_descriptor
from kinrec.recognize.detection import UNKNOWN, Detection
from kinrec.recognize.hough import scene_image_object
from kinrec.recognize.image_object import ImageObject, described_image, top_hypotheses
from kinrec.recognize.registry import Method, SceneContext, register

CAPACITY: dict[str, int] = {"sift": 300, "orb": 500}
"""Keypoints kept per view and per query (the detector's strongest first). ORB: OpenCV's default
500; SIFT: 300 (a 150 x 150 pixel object at 1 m gives 100-300), 156 kB per view."""


@dataclass(frozen=True)
class KeypointConfig:
    """The ``sift`` / ``orb`` pipelines (Neves et al.). TOML: ``[sift]`` / ``[orb]``."""

    ratio: float = RATIO
    """Lowe's ratio test: a match is good when d1 < ratio d2 (Lowe 2004: 0.8)."""
    min_matches: int = MIN_MATCHES
    """Good matches needed before a homography is tried (OpenCV's homography tutorial: 10)."""
    min_inliers: int = MIN_MATCHES
    """RANSAC inliers below which the object is unknown (the acceptance threshold)."""
    ransac_px: float = RANSAC_PX
    """RANSAC reprojection threshold (pixels)."""
    k: int = 5
    """Hypotheses (distinct objects) reported, best first."""


def object_keypoints(img: ImageObject, kind: KeypointKind) -> tuple[np.ndarray, np.ndarray]:
    """Keypoints of an object's grey image inside its mask (none without a grey image)."""
    if img.gray is None:
        return detect_keypoints(np.zeros((1, 1), np.uint8), np.zeros((1, 1), bool), kind)
    return detect_keypoints(img.gray, img.mask, kind, n_features=CAPACITY[kind])


def _descriptor(kind: KeypointKind):
    def fn(d: DescriptorInput) -> np.ndarray:
        xy, desc = object_keypoints(described_image(d), kind)
        return pack_keypoints(xy, desc, kind, CAPACITY[kind])
    return fn


register_descriptor("sift", _descriptor("sift"))
register_descriptor("orb", _descriptor("orb"))


class KeypointPipeline:
    """Name each object by the database view with the most RANSAC homography inliers."""

    kind: KeypointKind = "orb"

    def __init__(self, models: ModelViews, config: KeypointConfig | None = None,
                 describe: DescribeConfig | None = None) -> None:
        self.models = models
        self.cfg = config or KeypointConfig()
        self.views = [unpack_keypoints(row, self.kind) for row in models.descriptors[self.kind]]

    def inliers(self, xy: np.ndarray, desc: np.ndarray) -> np.ndarray:
        """(V,) RANSAC inliers of the query's keypoints against every database view."""
        cfg = self.cfg
        return np.array([homography_inliers(xy, vxy, ratio_matches(desc, vd, self.kind, ratio=cfg.ratio),
                                            min_matches=cfg.min_matches, reproj_px=cfg.ransac_px)
                         for vxy, vd in self.views], dtype=np.float64)

    def recognize(self, objects: list[ObjectDescription], scene: SceneContext | None = None) -> list[Detection]:
        m, cfg = self.models, self.cfg
        dets: list[Detection] = []
        for i, obj in enumerate(objects):
            t0 = time.perf_counter()
            img = scene_image_object(obj, scene)
            t1 = time.perf_counter()
            xy, desc = object_keypoints(img, self.kind)
            t2 = time.perf_counter()
            inl = self.inliers(xy, desc)
            hyps = top_hypotheses(m, np.where(inl > 0, inl, -np.inf), cfg.k, distance=1.0 / (1.0 + inl))
            best = float(inl.max()) if len(inl) else 0.0
            # Confidence: inliers / (inliers + min_inliers): 0.5 at the acceptance threshold.
            det = Detection(index=i, name=UNKNOWN, distance=1.0 / (1.0 + best),
                            confidence=best / (best + max(cfg.min_inliers, 1)), centroid=obj.centroid,
                            size=obj.size, hypotheses=hyps)
            if hyps and best >= cfg.min_inliers:
                det.name, det.category, det.color = hyps[0].name, hyps[0].category, hyps[0].color
            t3 = time.perf_counter()
            det.ms = {"projection": (t1 - t0) * 1e3, "keypoints": (t2 - t1) * 1e3,
                      "classification": (t3 - t2) * 1e3}
            dets.append(det)
        return dets


class SiftPipeline(KeypointPipeline):
    kind: KeypointKind = "sift"


class OrbPipeline(KeypointPipeline):
    kind: KeypointKind = "orb"


register(Method(
    name="sift", pipeline=SiftPipeline, config=KeypointConfig, table="sift", descriptors=("sift",),
    calibrate=None, summary="SIFT keypoints in the object's image region, FLANN + ratio test, RANSAC "
                            "homography inliers (Neves et al.)"))
register(Method(
    name="orb", pipeline=OrbPipeline, config=KeypointConfig, table="orb", descriptors=("orb",),
    calibrate=None, summary="ORB keypoints (the free stand-in for SURF), Hamming brute force + ratio test, "
                            "RANSAC homography inliers (Neves et al.)"))
