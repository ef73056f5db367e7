"""Fixtures for the segmentation tests: mOSD learn scenes and their ground truth (skip without ../shared)."""

from __future__ import annotations

import json
from pathlib import Path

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
