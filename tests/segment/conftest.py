"""Fixtures for the segmentation tests: mOSD learn scenes (skip without ../shared) and a scorer."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kinrec.io.pcd import read_pcd


@pytest.fixture(scope="session")
def mosd_dir(data_dir: Path) -> Path:
    path = data_dir / "mosd"
    if not (path / "learn").is_dir():
        pytest.skip(f"needs {path}/learn (mOSD scenes)")
    return path


@pytest.fixture(scope="session")
def mosd_gt(mosd_dir: Path) -> dict:
    return json.loads((mosd_dir / "groundtruth_learn.json").read_text())["scenes"]


@pytest.fixture(scope="session")
def load_scene(mosd_dir: Path):
    """learn<i> as (frame without labels, labels): the segmenter must not see the ground truth."""
    cache: dict[int, tuple] = {}

    def load(i: int):
        if i not in cache:
            frame = read_pcd(mosd_dir / "learn" / f"learn{i}.pcd")
            labels, frame.labels = frame.labels, None
            cache[i] = (frame, labels)
        return cache[i]

    return load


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
