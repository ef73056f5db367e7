"""Fixtures of the descriptor tests: the PCL 1.13 reference views, loaded once per session."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from kinrec.io.pcd import read_pcd


@dataclass
class RefView:
    """One reference view: its finite points and both normal sets, with PCL's records."""

    name: str
    points: np.ndarray                         # (N, 3) float32, finite points in file order
    file_normals: np.ndarray | None            # (N, 3) float32 from the view's file, or None
    estimated_normals: np.ndarray              # (N, 3) float32 PCL's, NaN rows kept
    record: dict                               # the reference JSON line

    def normal_set(self, key: str) -> tuple[np.ndarray, np.ndarray]:
        """(points, normals) with non-finite normals dropped, as PCL did before every descriptor."""
        normals = self.file_normals if key == "file_normals" else self.estimated_normals
        keep = np.isfinite(normals).all(axis=1)
        return self.points[keep], normals[keep].astype(np.float32)


def _load(reference_dir: Path, source: Path, record: dict, name: str) -> RefView:
    frame = read_pcd(source, drop_nan=True)
    est = read_pcd(reference_dir / record["estimated_normals"]["normals_file"])
    assert np.array_equal(est.points, frame.points), f"{name}: normals file rows do not follow the view"
    file_normals = frame.normals.astype(np.float32) if frame.normals is not None else None
    return RefView(name, frame.points, file_normals, est.normals.astype(np.float32), record)


@pytest.fixture(scope="session")
def ref_views(exactness_dirs: tuple[Path, Path]) -> list[RefView]:
    """The ``vfh_views`` views with PCL's descriptors: all 134 from ../shared, or tests/data's 4."""
    data_dir, reference_dir = exactness_dirs
    views = []
    for jsonl in sorted((reference_dir / "vfh_views").glob("*.jsonl")):
        obj = jsonl.stem
        for line in jsonl.read_text().splitlines():
            rec = json.loads(line)
            views.append(_load(reference_dir, data_dir / "vfh_views" / obj / rec["file"], rec,
                               f"{obj}/{rec['file']}"))
    return views


@pytest.fixture(scope="session")
def ref_samples(exactness_dirs: tuple[Path, Path]) -> list[RefView]:
    """``milk.pcd`` and ``bun0.pcd`` with PCL's descriptors (only ``bun0.pcd`` from tests/data)."""
    data_dir, reference_dir = exactness_dirs
    lines = (reference_dir / "pcl_samples.jsonl").read_text().splitlines()
    return [_load(reference_dir, data_dir / "pcl_samples" / rec["file"], rec, rec["file"])
            for rec in map(json.loads, lines)]


@pytest.fixture(scope="session")
def one_view(ref_views: list[RefView]) -> RefView:
    """A typical view (about 3.5k points at 1 m; the first view in both data sets)."""
    return ref_views[0]
