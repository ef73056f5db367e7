"""Writing segmentations out: JSON records, label images, overlays (with per-object texts)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from segment_synthetic import render

from kinrec.frame import Frame
from kinrec.io.pcd import read_pcd
from kinrec.segment import segment
from kinrec.segment.export import (
    overlay_image,
    scene_stem,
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
def test_scene_stem(name, stem):
    assert scene_stem(name) == stem
