"""Writing segmentations out: JSON records, label images, overlays (with per-object texts)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from segment_synthetic import render

from kinrec.frame import Frame
from kinrec.io.naming import frame_stem
from kinrec.io.pcd import read_pcd
from kinrec.segment import segment
from kinrec.segment.export import (
    label_boxes,
    overlay_image,
    segmentation_record,
    write_outputs,
    write_scene_images,
)

BOXES = [((-0.15, -0.05, 0), (-0.05, 0.05, 0.1)), ((0.05, -0.05, 0), (0.15, 0.06, 0.15))]


def test_record_is_json_and_complete():
    frame, _ = render(BOXES, width=320, height=240)
    seg = segment(frame)
    rec = json.loads(json.dumps(segmentation_record(seg, "x.pcd")))
    assert rec["scene"] == "x.pcd" and rec["method"] == "auto"
    assert {"plane", "inliers", "hull"} <= set(rec["tables"][0])
    assert [o["index"] for o in rec["objects"]] == [0, 1]
    assert all({"n_points", "centroid", "size", "bbox", "table"} <= set(o) for o in rec["objects"])
    assert rec["ms"]["total"] > 0


def test_overlay_outlines_and_labels():
    frame, label = render(BOXES, width=320, height=240)
    seg = segment(frame)
    plain = overlay_image(frame, seg)
    assert plain.shape == (240, 320, 3) and plain.dtype == np.uint8
    named = overlay_image(frame, seg, {0: "0 tall box", 1: "1 short box"})
    assert (named != plain).any()  # the longer labels draw more
    background = label == 0
    assert (plain.reshape(-1, 3)[background] == 0).all()  # nothing drawn where nothing was seen
    with pytest.raises(ValueError):
        overlay_image(frame.dropna(), seg)


def test_write_outputs_unorganised_frame(tmp_path):
    frame, _ = render(BOXES, width=320, height=240)
    cloud = Frame(points=frame.dropna().points, colors=frame.dropna().colors)  # no pixels, no camera
    seg = segment(cloud, "plane")
    written = write_outputs(cloud, seg, tmp_path, "scene")
    # No grid known: no PNGs, but the scene's points with their object labels.
    assert sorted(p.name for p in written) == ["scene_labels.pcd", "scene_object0.pcd", "scene_object1.pcd"]
    labelled = read_pcd(tmp_path / "scene_labels.pcd")
    np.testing.assert_array_equal(labelled.labels, seg.point_labels(len(cloud)))
    assert set(np.unique(labelled.labels)) == {0, 1, 2}


def test_unorganised_frame_images_by_projection(tmp_path):
    frame, _ = render(BOXES, width=320, height=240)
    organised = segment(frame)
    truth = organised.label_image(frame.shape)
    # With the camera known, the projection is the organised frame's own image.
    cloud = Frame(points=frame.dropna().points, colors=frame.dropna().colors, intrinsics=frame.intrinsics)
    seg = segment(cloud)
    names = sorted(p.name for p in write_scene_images(cloud, seg, tmp_path, "scene"))
    assert names == ["scene_labels.pcd", "scene_labels.png", "scene_overlay.png"]
    labels = cv2.imread(str(tmp_path / "scene_labels.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(labels, truth)
    # Without it, a pinhole fit: the grid starts at the cloud's first column and row.
    seg = segment(Frame(points=cloud.points, colors=cloud.colors))
    assert seg.projection.source == "pinhole fit"
    rows, cols = np.nonzero(np.isfinite(frame.image(frame.points[:, 2])))
    h, w = seg.projection.shape
    np.testing.assert_array_equal(seg.label_image(), truth[rows.min():rows.min() + h, cols.min():cols.min() + w])


@pytest.mark.parametrize(("name", "stem"), [("000004-color.png", "000004"), ("000004_rgb.png", "000004"),
                                            ("a_depth.png", "a"), ("scene.pcd", "scene"),
                                            ("rgb.png", "rgb"), ("my_scene-2.pcd", "my_scene-2"),
                                            ("cloud_rgb.pcd", "cloud_rgb")])
def test_outputs_are_named_by_the_one_frame_stem_rule(name, stem):
    assert frame_stem(name) == stem  # segment's outputs use io's rule (kinrec.io.naming), not one of their own


def _overlap(a, b) -> bool:  # noqa: ANN001
    return a[0] <= b[2] and b[0] <= a[2] and a[1] <= b[3] and b[1] <= a[3]


def test_label_boxes_sit_inside_their_objects_and_do_not_cover_each_other():
    """Two objects side by side whose most interior pixels lie 70 px apart, with labels 100 px wide:
    the second label moves to another interior spot of its own object instead of covering the first
    (at its best spot it would); a lone object's label is centred on its most interior pixels; boxes
    stay inside the image."""
    h, w = 120, 160
    left, right = np.zeros((h, w), np.uint8), np.zeros((h, w), np.uint8)
    left[10:110, 10:80] = 1
    right[10:110, 80:150] = 1
    boxes = label_boxes([left, right], [(100, 12), (100, 12)])
    # Centred on its own most interior pixel (the first, in pixel order), the right label would cover
    # the left one.
    inner = cv2.distanceTransform(right, cv2.DIST_L2, 3)
    v, u = np.argwhere(inner == inner.max())[0]
    naive = (min(u - 50, w - 101), v - 6, min(u - 50, w - 101) + 100, v + 6)
    assert _overlap(naive, boxes[0])
    assert not _overlap(*boxes)
    for (x0, y0, x1, y1), m in zip(boxes, (left, right)):
        assert 0 <= x0 < x1 < w and 0 <= y0 < y1 < h
        assert m[(y0 + y1) // 2, (x0 + x1) // 2] == 1  # centred on its own object
    x0, y0, x1, y1 = label_boxes([left], [(20, 10)])[0]
    assert (x1 - x0, y1 - y0) == (20, 10)
    assert abs((x0 + x1) / 2 - 44.5) <= 1 and 44 <= (y0 + y1) / 2 <= 76  # on the ridge of most interior pixels
    corner = np.zeros((h, w), np.uint8)
    corner[0:8, 0:8] = 1
    x0, y0, x1, y1 = label_boxes([corner], [(60, 20)])[0]
    assert (x0, y0) == (0, 0)  # pushed inside the image

