"""Object-level segmentation scoring on mOSD (the protocol of ../shared/reference/README.md section 6).

A ground-truth object (the union of its ``mask_labels`` in the PCD ``label`` field) and a predicted object
match when their pixel IoU over the valid pixels (label != 0, i.e. finite points) is at least 0.5,
one-to-one (greedy by IoU; with IoU >= 0.5 and disjoint predictions a match is unique anyway).
Kept here, not in kinrec, because kinrec.evaluate owns the library's matching code.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

GROUPS = {"boxes": range(0, 17), "stacked": range(17, 25), "occluded": range(25, 33),
          "cylindric": range(33, 45)}


@dataclass
class Counts:
    tp: int = 0
    n_pred: int = 0
    n_gt: int = 0
    best_iou: list[float] = field(default_factory=list)  # per ground-truth object, its best prediction

    def __iadd__(self, other: Counts) -> Counts:
        self.tp += other.tp
        self.n_pred += other.n_pred
        self.n_gt += other.n_gt
        self.best_iou += other.best_iou
        return self

    @property
    def mean_iou(self) -> float:
        return float(np.mean(self.best_iou)) if self.best_iou else 0.0

    @property
    def precision(self) -> float:
        return self.tp / self.n_pred if self.n_pred else 0.0

    @property
    def recall(self) -> float:
        return self.tp / self.n_gt if self.n_gt else 0.0

    @property
    def f1(self) -> float:
        d = self.n_pred + self.n_gt
        return 2 * self.tp / d if d else 1.0


def score_scene(pred: np.ndarray, gt_labels: np.ndarray, gt_objects: list[list[int]]) -> Counts:
    """pred: (N,) int predicted object id per point (0 none); gt_labels: (N,) PCD ``label`` field;
    gt_objects: the ``mask_labels`` of each ground-truth object."""
    pred = np.asarray(pred).ravel().astype(np.int64)
    gt_labels = np.asarray(gt_labels).ravel()
    valid = gt_labels != 0
    pred = np.where(valid, pred, 0)
    gt = np.zeros(len(gt_labels), dtype=np.int64)
    for j, labels in enumerate(gt_objects):
        gt[np.isin(gt_labels, labels)] = j + 1
    pred_ids = np.unique(pred[pred > 0])
    n_gt, n_pred = len(gt_objects), len(pred_ids)
    if n_pred == 0 or n_gt == 0:
        return Counts(0, n_pred, n_gt, [0.0] * n_gt)
    remap = np.zeros(pred.max() + 1, dtype=np.int64)
    remap[pred_ids] = np.arange(1, n_pred + 1)
    p = remap[pred]
    cells = (n_pred + 1) * (n_gt + 1)
    joint = np.bincount(p * (n_gt + 1) + gt, minlength=cells).reshape(n_pred + 1, n_gt + 1)
    inter = joint[1:, 1:].astype(np.float64)
    area_p = joint[1:, :].sum(1)[:, None]
    area_g = joint[:, 1:].sum(0)[None, :]
    iou = inter / (area_p + area_g - inter)
    tp = 0
    used_p, used_g = set(), set()
    for k in np.argsort(-iou, axis=None):
        i, j = divmod(int(k), n_gt)
        if iou[i, j] < 0.5:
            break
        if i in used_p or j in used_g:
            continue
        used_p.add(i)
        used_g.add(j)
        tp += 1
    return Counts(tp, n_pred, n_gt, iou.max(axis=0).tolist())


def group_of(scene_index: int) -> str:
    return next(name for name, r in GROUPS.items() if scene_index in r)
