"""Method "plane" (PCL's dominant-plane pipeline) against PCL 1.13's own run on mOSD, and synthetic frames."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from segment_synthetic import render, table_plane_camera

from kinrec.segment import SegmentConfig, segment


@pytest.mark.parametrize("scene", [0, 20, 36])
def test_plane_matches_pcl(scene, load_scene, reference_dir):
    ref = json.loads((reference_dir / "mosd_segment" / f"learn{scene}.json").read_text())
    frame, _ = load_scene(scene)
    seg = segment(frame, "plane")
    assert seg.method == "plane" and len(seg.tables) == 1
    plane = seg.tables[0].coefficients
    ref_plane = np.asarray(ref["plane"])
    assert math.degrees(math.acos(min(1.0, plane[:3] @ ref_plane[:3]))) < 0.5
    assert abs(plane[3] - ref_plane[3]) < 0.003
    assert plane[3] > 0 and abs(np.linalg.norm(plane[:3]) - 1) < 1e-9
    assert abs(seg.tables[0].n_inliers - ref["plane_inliers"]) < 0.02 * ref["plane_inliers"]
    assert len(seg.objects) == ref["n_clusters"]
    for obj, cl in zip(seg.objects, ref["clusters"]):
        assert obj.index == cl["index"]
        assert abs(obj.n_points - cl["n_points"]) <= 0.03 * cl["n_points"]
        assert np.linalg.norm(obj.centroid - np.asarray(cl["centroid"])) < 0.005


def test_plane_objects_are_consistent(load_scene):
    frame, _ = load_scene(13)
    seg = segment(frame, "plane")
    sizes = [o.n_points for o in seg.objects]
    assert sizes == sorted(sizes, reverse=True)
    seen = np.zeros(len(frame), dtype=bool)
    for obj in seg.objects:
        assert not seen[obj.indices].any()  # objects are disjoint
        seen[obj.indices] = True
        assert np.isfinite(frame.points[obj.indices]).all()
        np.testing.assert_allclose(obj.centroid, frame.points[obj.indices].mean(axis=0), atol=1e-5)
        assert obj.mask.shape == frame.shape and obj.mask.sum() == obj.n_points
        u0, v0, u1, v1 = obj.bbox
        rows, cols = np.nonzero(obj.mask)
        assert (u0, v0, u1, v1) == (cols.min(), rows.min(), cols.max(), rows.max())
        h = seg.tables[0].height(obj.points)
        assert h.min() >= SegmentConfig().height_min - 1e-6


def test_synthetic_two_boxes_exact_sizes():
    frame, _ = render([((-0.15, -0.05, 0), (-0.05, 0.05, 0.1)), ((0.05, -0.05, 0), (0.15, 0.06, 0.15))],
                      width=320, height=240)
    seg = segment(frame, "plane")
    np.testing.assert_allclose(seg.tables[0].coefficients, table_plane_camera(), atol=1e-4)
    assert len(seg.objects) == 2
    tall, short = seg.objects  # the taller box shows more points
    assert tall.size[2] == pytest.approx(0.15, abs=0.004)
    assert short.size[2] == pytest.approx(0.10, abs=0.004)
    assert tall.size[0] == pytest.approx(0.11, abs=0.01)  # width >= depth, across the table
    assert tall.size[0] >= tall.size[1]


def test_empty_and_tiny_frames():
    from kinrec.frame import Frame

    empty = Frame(points=np.full((12, 3), np.nan, dtype=np.float32), shape=(3, 4))
    for method in ("plane", "tables", "auto"):
        seg = segment(empty, method)
        assert seg.objects == [] and "total" in seg.ms


def test_unknown_method_raises():
    frame, _ = render([], width=64, height=48)
    with pytest.raises(ValueError, match="unknown segmentation method"):
        segment(frame, "lccp")
