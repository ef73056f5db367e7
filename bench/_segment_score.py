"""Object-level segmentation scoring on mOSD (the protocol of ../shared/reference/README.md section 6).

A ground-truth object (the union of its ``mask_labels`` in the PCD ``label`` field) and a predicted object
match when their pixel IoU over the valid pixels (label != 0, i.e. finite points) is at least 0.5,
one-to-one (greedy by IoU; with IoU >= 0.5 and disjoint predictions a match is unique anyway).

An unmatched ground-truth object is **under-segmented** when one prediction holds at least half of its
pixels (it was found, but merged into something bigger: with IoU < 0.5 that prediction is more than twice
its size), **over-segmented** when its pixels are spread over two or more predictions, each holding at
least 10% of it but none half, and **missed** otherwise.
Kept here, not in kinrec, because kinrec.evaluate owns the library's matching code.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Scene groups of mOSD: learn (learn0-44) and dev (test44-64, even numbers).
LEARN_GROUPS = {"boxes": range(0, 17), "stacked": range(17, 25), "occluded": range(25, 33),
                "cylindric": range(33, 45)}
DEV_GROUPS = {"mixed": range(44, 55, 2), "complex": range(56, 65, 2)}
GROUPS = LEARN_GROUPS  # the learn table's columns
ALL_GROUPS = (*LEARN_GROUPS, *DEV_GROUPS)
LEARN_SCENES = [f"learn{i}" for i in range(45)]
DEV_SCENES = [f"test{i}" for i in range(44, 65, 2)]


@dataclass
class Counts:
    tp: int = 0
    n_pred: int = 0
    n_gt: int = 0
    best_iou: list[float] = field(default_factory=list)  # per ground-truth object, its best prediction
    under: int = 0
    over: int = 0

    def __iadd__(self, other: Counts) -> Counts:
        self.tp += other.tp
        self.n_pred += other.n_pred
        self.n_gt += other.n_gt
        self.best_iou += other.best_iou
        self.under += other.under
        self.over += other.over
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
    share = inter / np.maximum(area_g, 1)  # (P, G) fraction of each ground-truth object in each prediction
    under = over = 0
    for j in range(n_gt):
        if j in used_g:
            continue
        if share[:, j].max() >= 0.5:
            under += 1
        elif np.count_nonzero(share[:, j] >= 0.1) >= 2:
            over += 1
    return Counts(tp, n_pred, n_gt, iou.max(axis=0).tolist(), under, over)


def group_of(scene: int | str) -> str:
    """Scene group of ``learn<i>`` / ``test<i>`` (or a learn index)."""
    if isinstance(scene, str):
        table = DEV_GROUPS if scene.startswith("test") else LEARN_GROUPS
        i = int(scene.lstrip("learnst"))
    else:
        table, i = LEARN_GROUPS, scene
    return next(name for name, r in table.items() if i in r)
