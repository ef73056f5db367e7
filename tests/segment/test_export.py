"""Writing segmentations out: JSON records, label images, overlays (with per-object texts)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from segment_synthetic import render

from kinrec.segment import segment
from kinrec.segment.export import overlay_image, segmentation_record, write_outputs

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
    cloud = frame.dropna()
    seg = segment(cloud, "plane")
    written = write_outputs(cloud, seg, tmp_path, "scene")
    assert sorted(p.name for p in written) == ["scene_object0.pcd", "scene_object1.pcd"]  # no PNGs
