"""Object matching for the segmentation tests (the mOSD protocol: IoU >= 0.5 over valid pixels, one-to-one)."""

from __future__ import annotations

import numpy as np


def match_objects(pred: np.ndarray, gt: np.ndarray, n_gt: int, valid: np.ndarray) -> tuple[int, int]:
    """(true positives, predictions): predicted and ground-truth ids (0 none, 1..) matched one-to-one at
    pixel IoU >= 0.5 over the valid pixels (with IoU > 0.5 a match is unique)."""
    pred = np.where(valid, pred, 0).ravel()
    gt = np.where(valid, gt, 0).ravel()
    ids = np.unique(pred[pred > 0])
    tp = 0
    for j in range(1, n_gt + 1):
        g = gt == j
        for i in ids:
            p = pred == i
            inter = np.count_nonzero(p & g)
            if inter and inter / np.count_nonzero(p | g) >= 0.5:
                tp += 1
                break
    return tp, len(ids)


def gt_ids(labels: np.ndarray, objects: list[dict]) -> np.ndarray:
    out = np.zeros(len(labels), dtype=np.int64)
    for j, obj in enumerate(objects):
        out[np.isin(labels, obj["mask_labels"])] = j + 1
    return out
