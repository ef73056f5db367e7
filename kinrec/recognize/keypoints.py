"""The 2D keypoint pipelines (Neves et al.): ``sift`` and ``orb`` (the patent-free stand-in for the
paper's SURF). Each object's grey region of interest (blanked outside its mask) gives keypoints and
descriptors, matched against one index of all database views' descriptors (built once per
pipeline, ``kinrec.features.keypoint_index``) with Lowe's ratio test against the nearest descriptor
of another object; each good match votes for its view, the ``verify_views`` best-voted views are
checked by a RANSAC homography, and the view keeping the most inliers names the object, unless it
keeps fewer than ``min_inliers``.

The database stores each view's keypoints under ``sift`` / ``orb`` as one fixed-length row
(``kinrec.features.pack_keypoints``: count, positions, descriptors, zero-padded to
``CAPACITY`` keypoints), so the (V, D) descriptor store holds them without a schema change.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from kinrec.db.views import ModelViews
from kinrec.features import (
    KEYPOINT_MIN_MATCHES,
    KEYPOINT_RANSAC_PX,
    KEYPOINT_RATIO,
    KeypointIndex,
    KeypointKind,
    detect_keypoints,
    homography_inliers,
    index_matches,
    keypoint_index,
    pack_keypoints,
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

    ratio: float = KEYPOINT_RATIO
    """Lowe's ratio test: a match is good when d1 < ratio d2, d2 the nearest descriptor of another
    object (Lowe 2004: 0.8)."""
    min_matches: int = 4
    """Good matches (votes) a view needs before a homography is tried: a homography's minimum, 4.
    OpenCV's tutorial's 10 named fewer mosd/learn objects (leave one scene out, ground-truth masks:
    orb 0.578 -> 0.697, sift 0.550 -> 0.651 with 4); acceptance stays with ``min_inliers``."""
    min_inliers: int = KEYPOINT_MIN_MATCHES
    """RANSAC inliers below which the object is unknown (the acceptance threshold)."""
    ransac_px: float = KEYPOINT_RANSAC_PX
    """RANSAC reprojection threshold (pixels)."""
    verify_views: int = 5
    """Best-voted views checked by RANSAC (Lowe 2004 verifies only the Hough-voted clusters; one
    RANSAC costs ~1 ms, so 5 keep an object within the 20 ms budget)."""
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


def database_inliers(index: KeypointIndex, xy: np.ndarray, desc: np.ndarray,
                     cfg: KeypointConfig | None = None) -> np.ndarray:
    """(V,) RANSAC homography inliers of one object's keypoints against a database index.

    Each good match (``index_matches``: ratio test against another object's nearest descriptor)
    votes for its view; the ``cfg.verify_views`` best-voted views with at least ``cfg.min_matches``
    votes are verified by RANSAC on their matches; every other view gets 0.

    Args:
        index: ``keypoint_index`` of the database's V views; xy: (Q, 2) float32 keypoints;
            desc: (Q, D) their descriptors.
    """
    cfg = cfg or KeypointConfig()
    out = np.zeros(len(index.xy), np.float64)
    matches = index_matches(index, desc, ratio=cfg.ratio)
    if not len(matches):
        return out
    votes = np.bincount(matches[:, 1], minlength=len(out))
    order = np.argsort(-votes, kind="stable")[:max(cfg.verify_views, 1)]
    for v in order[votes[order] >= max(cfg.min_matches, 4)]:
        mv = matches[matches[:, 1] == v]
        out[v] = homography_inliers(xy, index.xy[v], mv[:, [0, 2]], min_matches=cfg.min_matches,
                                    reproj_px=cfg.ransac_px)
    return out


class KeypointPipeline:
    """Name each object by the database view with the most RANSAC homography inliers."""

    kind: KeypointKind = "orb"

    def __init__(self, models: ModelViews, config: KeypointConfig | None = None,
                 describe: DescribeConfig | None = None) -> None:
        self.models = models
        self.cfg = config or KeypointConfig()
        views = [unpack_keypoints(row, self.kind) for row in models.descriptors[self.kind]]
        _, groups = np.unique(np.asarray(models.names, str), return_inverse=True)
        self.index = keypoint_index(views, groups, self.kind)

    def inliers(self, xy: np.ndarray, desc: np.ndarray) -> np.ndarray:
        """(V,) RANSAC inliers of the query's keypoints against the best-voted database views."""
        return database_inliers(self.index, xy, desc, self.cfg)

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
                det.accept(hyps[0])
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
    calibrate=None, summary="ORB keypoints (the free stand-in for SURF), FLANN LSH + ratio test, "
                            "RANSAC homography inliers (Neves et al.)"))
