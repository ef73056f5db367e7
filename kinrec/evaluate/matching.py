"""Match detections to ground-truth objects, one to one.

A detection and a ground-truth object can match by the strongest evidence both carry:

1. **mask IoU** >= ``iou_min`` (0.5) when both have point indices or pixel masks: |A ∩ B| / |A ∪ B|
   over valid (finite) points — the segmentation score of the mOSD / PCL reference
   (``../shared/reference`` section 6: "IoU >= 0.5, one-to-one");
2. else **2-D box IoU** >= ``box_iou_min`` (0.5) of inclusive pixel boxes (PASCAL VOC);
3. else **centroid distance** <= ``centroid_max_m`` (0.05 m).

The assignment is one-to-one and maximises the summed score (IoU, or 1 - d / d_max for centroids)
with the Hungarian method (``scipy.optimize.linear_sum_assignment``); pairs below their threshold
never match. With IoU >= 0.5 every object has at most one candidate anyway (two regions with IoU > 0.5
against the same disjoint masks cannot exist), so the Hungarian and the greedy assignment agree
there; they can differ only for boxes and centroids.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from scipy.optimize import linear_sum_assignment


class Region(Protocol):
    """What matching reads from a detection, a ``SceneObject`` or a ``GTObject`` (any may be None)."""

    indices: np.ndarray | None
    mask: np.ndarray | None
    bbox: tuple[float, float, float, float] | None
    centroid: np.ndarray | None


@dataclass(frozen=True)
class MatchCriteria:
    """Thresholds of ``match_regions`` (defaults: the reference protocol's)."""

    iou_min: float = 0.5
    box_iou_min: float = 0.5
    centroid_max_m: float = 0.05


@dataclass
class Matching:
    """A one-to-one assignment of detections (rows) to ground-truth objects (columns).

    Attributes:
        det_to_gt: (D,) int64, the matched GT index of each detection or -1.
        gt_to_det: (G,) int64, the matched detection index of each GT object or -1.
        score: (D, G) float64 pair scores (IoU, box IoU, or 1 - d/d_max); 0 where not comparable.
        criterion: (D, G) str: "mask", "box", "centroid" or "" (nothing to compare).
        iou: (D,) float64, the matched pair's mask or box IoU (NaN when unmatched or by centroid).
    """

    det_to_gt: np.ndarray
    gt_to_det: np.ndarray
    score: np.ndarray
    criterion: np.ndarray
    iou: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def pairs(self) -> list[tuple[int, int]]:
        return [(int(d), int(g)) for d, g in enumerate(self.det_to_gt) if g >= 0]


def index_iou(a: np.ndarray, b: np.ndarray) -> float:
    """IoU of two point-index sets: |A ∩ B| / |A ∪ B| (0 when both are empty).

    a, b: (K,) integer indices into the same frame (duplicates ignored).
    """
    a, b = np.unique(a), np.unique(b)
    union = len(a) + len(b)
    if union == 0:
        return 0.0
    inter = len(np.intersect1d(a, b, assume_unique=True))
    return inter / (union - inter)


def mask_iou(a: np.ndarray, b: np.ndarray, valid: np.ndarray | None = None) -> float:
    """IoU of two (H, W) bool masks, counting only pixels where ``valid`` (H, W) bool holds."""
    a, b = np.asarray(a, bool), np.asarray(b, bool)
    if valid is not None:
        a, b = a & valid, b & valid
    union = np.count_nonzero(a | b)
    return 0.0 if union == 0 else np.count_nonzero(a & b) / union


def box_iou(a: tuple[float, float, float, float], b: tuple[float, float, float, float]) -> float:
    """IoU of two inclusive pixel boxes (u0, v0, u1, v1): a box covers (u1 - u0 + 1)(v1 - v0 + 1) pixels."""
    iw = min(a[2], b[2]) - max(a[0], b[0]) + 1
    ih = min(a[3], b[3]) - max(a[1], b[1]) + 1
    if iw <= 0 or ih <= 0:
        return 0.0
    inter = iw * ih
    area = (lambda r: (r[2] - r[0] + 1) * (r[3] - r[1] + 1))
    return float(inter / (area(a) + area(b) - inter))


def _point_set(r: Region) -> np.ndarray | None:
    if getattr(r, "indices", None) is not None:
        return np.asarray(r.indices)
    if getattr(r, "mask", None) is not None:
        return np.flatnonzero(np.asarray(r.mask).ravel())
    return None


def pair_score(det: Region, gt: Region, valid: np.ndarray | None = None,
               criteria: MatchCriteria = MatchCriteria()) -> tuple[str, float, bool]:
    """(criterion, score, passes) for one detection / GT pair, by the strongest shared evidence.

    valid: (N,) bool finite points of the frame, so masks only count valid pixels.
    """
    a, b = _point_set(det), _point_set(gt)
    if a is not None and b is not None:
        if valid is not None:
            a, b = a[valid[a]], b[valid[b]]
        iou = index_iou(a, b)
        return "mask", iou, iou >= criteria.iou_min
    box_a, box_b = getattr(det, "bbox", None), getattr(gt, "bbox", None)
    if box_a is not None and box_b is not None:
        iou = box_iou(box_a, box_b)
        return "box", iou, iou >= criteria.box_iou_min
    c_a, c_b = getattr(det, "centroid", None), getattr(gt, "centroid", None)
    if c_a is not None and c_b is not None:
        d = float(np.linalg.norm(np.asarray(c_a, float) - np.asarray(c_b, float)))
        return "centroid", max(0.0, 1.0 - d / criteria.centroid_max_m), d <= criteria.centroid_max_m
    return "", 0.0, False


def match_regions(detections: list[Region], truths: list[Region], *, valid: np.ndarray | None = None,
                  criteria: MatchCriteria = MatchCriteria()) -> Matching:
    """One-to-one match of detections to ground-truth objects (Hungarian on the pair scores).

    Returns a ``Matching``; only pairs passing their criterion's threshold are matched.
    """
    n_det, n_gt = len(detections), len(truths)
    score = np.zeros((n_det, n_gt))
    ok = np.zeros((n_det, n_gt), dtype=bool)
    crit = np.full((n_det, n_gt), "", dtype=object)
    for i, det in enumerate(detections):
        for j, gt in enumerate(truths):
            crit[i, j], score[i, j], ok[i, j] = pair_score(det, gt, valid, criteria)
    det_to_gt = np.full(n_det, -1, dtype=np.int64)
    gt_to_det = np.full(n_gt, -1, dtype=np.int64)
    iou = np.full(n_det, np.nan)
    if ok.any():
        # Ineligible pairs weigh a large negative: the assignment first maximises the number of
        # eligible pairs, then their summed score.
        weights = np.where(ok, score, -1e6)
        rows, cols = linear_sum_assignment(weights, maximize=True)
        for i, j in zip(rows, cols):
            if ok[i, j]:
                det_to_gt[i], gt_to_det[j] = j, i
                if crit[i, j] in ("mask", "box"):
                    iou[i] = score[i, j]
    return Matching(det_to_gt=det_to_gt, gt_to_det=gt_to_det, score=score, criterion=crit, iou=iou)
