"""``kinrec.segment.segment`` ("auto") gives the same objects, point for point, as the segmenter whose
figures are in bench/results/segment.md: a speed-up must leave every label where it was."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from kinrec.io.pcd import read_pcd
from kinrec.segment import segment

# sha256 (first 16 hex digits) of ``Segmentation.point_labels`` (uint16 per point) of "auto" with the
# default config, recorded before the speed work of issue 10: a stacked and an occluded learn scene, a
# cluttered dev scene and a dev scene stored unorganised (projected onto the Kinect grid). test56's was
# "2e77f2f75c8c6ee1" until the colour split's k-means ran on 500 instead of 2000 pixels per piece
# (SegmentConfig.colour_split_sample; learn and dev F1 unchanged, see bench/results/segment.md).
DIGESTS = {
    ("learn", "learn20"): "5c848b1abcf93acb",
    ("learn", "learn30"): "abc726c4ac366fa1",
    ("dev", "test64"): "764410c73eceb061",
    ("dev", "test56"): "5aa6da89ea1e6bbd",
}


@pytest.mark.parametrize(("split", "scene"), list(DIGESTS))
def test_auto_labels_unchanged_on_mosd(mosd_dir: Path, split: str, scene: str) -> None:
    path = mosd_dir / split / f"{scene}.pcd"
    if not path.is_file():
        pytest.skip(f"needs {path} (mOSD {split} scenes)")
    frame = read_pcd(path)
    frame.labels = None  # the segmenter never sees the ground truth
    seg = segment(frame)
    labels = seg.point_labels(len(frame))
    assert labels.dtype.name == "uint16" and labels.max() >= 2
    assert hashlib.sha256(labels.tobytes()).hexdigest()[:16] == DIGESTS[split, scene]
    if scene == "test56":
        assert seg.path == "projected"
