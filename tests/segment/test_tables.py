"""Method "tables" (RoboCup thesis detector): several tables, 2-D object clustering, minimum height."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
from segment_synthetic import render

from kinrec.frame import Frame
from kinrec.segment import SegmentConfig, segment
from kinrec.segment.tables import ransac_plane_early_stop, voxel_normals


def test_tables_finds_the_mosd_table(load_scene, reference_dir):
    ref = json.loads((reference_dir / "mosd_segment" / "learn0.json").read_text())
    frame, _ = load_scene(0)
    seg = segment(frame, "tables")
    assert seg.method == "tables" and len(seg.tables) >= 1
    plane = seg.tables[0].coefficients
    assert math.degrees(math.acos(min(1.0, plane[:3] @ np.asarray(ref["plane"][:3])))) < 2.0
    assert abs(plane[3] - ref["plane"][3]) < 0.01
    assert 1 <= len(seg.objects) <= 3
    assert all(o.size[2] >= SegmentConfig().object_min_height for o in seg.objects)
    assert all(o.table == 0 for o in seg.objects)


def _two_tables() -> Frame:
    """Two synthetic tables at different heights side by side (the second 20 cm lower, so farther)."""
    left, _ = render([((-0.3, -0.1, 0), (-0.2, 0.0, 0.12))], table_half=0.5, width=320, height=240)
    right, _ = render([((0.25, -0.1, 0), (0.33, -0.02, 0.1))], table_half=0.5, width=320, height=240)
    pts_l, pts_r = left.points.copy(), right.points.copy()
    u = np.arange(320)[None, :].repeat(240, 0).ravel()
    # Right half of the image: the right frame, pushed 0.2 m further along the ray direction.
    pts = np.where((u < 160)[:, None], pts_l, pts_r * 1.3)
    cols = np.where((u < 160)[:, None], left.colors, right.colors)
    return Frame(points=pts, colors=cols, shape=(240, 320), intrinsics=left.intrinsics)


def test_several_tables():
    frame = _two_tables()
    seg = segment(frame, "tables")
    assert len(seg.tables) == 2
    d = sorted(t.coefficients[3] for t in seg.tables)
    assert d[1] - d[0] > 0.1  # two distinct heights
    assert len(seg.objects) == 2
    assert {o.table for o in seg.objects} == {0, 1}
    # The dominant-plane method sees one table only.
    assert len(segment(frame, "plane").tables) == 1


def test_min_height_drops_flat_objects():
    frame, _ = render([((-0.15, -0.05, 0), (-0.05, 0.05, 0.04)), ((0.05, -0.05, 0), (0.15, 0.05, 0.12))],
                      width=320, height=240)
    seg = segment(frame, "tables")
    assert len(seg.objects) == 1 and seg.objects[0].size[2] > 0.1
    low = dataclasses.replace(SegmentConfig(), object_min_height=0.03)
    assert len(segment(frame, "tables", low).objects) == 2


def test_given_table_normal():
    frame, _ = render([((-0.05, -0.05, 0), (0.05, 0.05, 0.1))], width=320, height=240)
    n = (0.0, -math.sqrt(0.5), -math.sqrt(0.5))
    seg = segment(frame, "tables", dataclasses.replace(SegmentConfig(), table_normal=n))
    assert len(seg.tables) == 1 and len(seg.objects) == 1
    wrong = dataclasses.replace(SegmentConfig(), table_normal=(1.0, 0.0, 0.0))
    assert segment(frame, "tables", wrong).tables == []


def test_ransac_early_stop_and_normals():
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-1, 1, 500), rng.uniform(-1, 1, 500), np.full(500, 2.0)])
    plane, inliers = ransac_plane_early_stop(pts, 0.01, 100, 0.99, seed=3)
    assert inliers.all()
    np.testing.assert_allclose(plane, [0, 0, -1, 2], atol=1e-9)
    n = voxel_normals(pts, 10)
    np.testing.assert_allclose(n, np.tile([0, 0, -1.0], (500, 1)), atol=1e-6)  # towards the camera
