"""Ground-truth files: loading, validation messages, discovery, and locating objects in frames."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kinrec.errors import InputError
from kinrec.frame import Frame
from kinrec.io.groundtruth import (
    find_groundtruth,
    gt_objects,
    load_groundtruth,
    parse_groundtruth,
)


def _write(tmp_path: Path, data, name: str = "groundtruth.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


def _doc(**obj) -> dict:
    return {"scenes": {"s0": {"objects": [{"name": "mug", **obj}]}}}


def test_load_minimal_and_full_object(tmp_path):
    pose = np.eye(4)
    pose[:3, 3] = [0.1, 0.2, 0.9]
    data = {"dataset": "x", "scenes": {"s0": {
        "objects": [{"name": "mug", "category": "mug", "mask_labels": [20, 21], "bbox": [1, 2, 3, 4],
                     "centroid": [0, 0, 1], "pose": pose.tolist(), "visibility": "partial",
                     "support": "table", "note": "kept"}],
        "unknown": [{"name": "stranger", "mask_labels": [30]}], "table_labels": [1]}}}
    gt = load_groundtruth(_write(tmp_path, data))
    scene = gt.scene("s0")
    assert gt.scene("/some/where/s0.pcd") is scene and "s0" in gt and len(gt) == 1
    obj = scene.objects[0]
    assert obj.mask_labels == (20, 21) and obj.bbox == (1, 2, 3, 4) and obj.visibility == "partial"
    np.testing.assert_allclose(obj.pose, pose)
    assert obj.extra == {"note": "kept"}
    assert [o.name for o in scene.unknown] == ["stranger"] and scene.table_labels == (1,)
    assert gt.names == ["mug"] and gt.meta == {"dataset": "x"}


@pytest.mark.parametrize("obj, where", [
    ({"bbox": [3, 0, 1, 2]}, "scenes.s0.objects[0].bbox"),
    ({"bbox": [0, 1, 2]}, "scenes.s0.objects[0].bbox"),
    ({"mask_labels": [20, "x"]}, "scenes.s0.objects[0].mask_labels[1]"),
    ({"mask_labels": []}, "scenes.s0.objects[0].mask_labels"),
    ({"centroid": [0, 0, None, 1]}, "scenes.s0.objects[0].centroid"),
    ({"visibility": "most"}, "scenes.s0.objects[0].visibility"),
    ({"pose": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}, "scenes.s0.objects[0].pose"),
    ({"name": ""}, "scenes.s0.objects[0].name"),
    ({"category": 3}, "scenes.s0.objects[0].category"),
])
def test_bad_object_names_file_and_json_path(tmp_path, obj, where):
    path = _write(tmp_path, _doc(**obj))
    with pytest.raises(InputError) as err:
        load_groundtruth(path)
    assert err.value.path == str(path)
    assert where in err.value.message


@pytest.mark.parametrize("data, where", [
    ([], "(top level)"),
    ({"scene": {}}, "(top level)"),
    ({"scenes": []}, "scenes"),
    ({"scenes": {"a": {"objects": {}}}}, "scenes.a.objects"),
    ({"scenes": {"a": {}}}, "scenes.a"),
    ({"scenes": {"a": {"objects": [{"category": "box"}]}}}, "scenes.a.objects[0]"),
    ({"scenes": {"a": {"objects": [{"name": "p", "mask_labels": [20]}],
                       "unknown": [{"name": "q", "mask_labels": [20]}]}}}, "scenes.a.unknown[0].mask_labels"),
])
def test_bad_structure(data, where):
    with pytest.raises(InputError) as err:
        parse_groundtruth(data, "gt.json")
    assert where in err.value.message and err.value.path == "gt.json"


def test_unreadable_files(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_groundtruth(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{\"scenes\": {")
    with pytest.raises(InputError, match="not valid JSON.*line 1"):
        load_groundtruth(bad)


def test_find_groundtruth(tmp_path):
    data = tmp_path / "mosd"
    (data / "learn").mkdir(parents=True)
    assert find_groundtruth(data / "learn") is None
    _write(data, {"scenes": {}}, "groundtruth_test.json")
    assert find_groundtruth(data / "learn") == data / "groundtruth_test.json"  # the only candidate
    _write(data, {"scenes": {}}, "groundtruth_learn.json")
    assert find_groundtruth(data / "learn") == data / "groundtruth_learn.json"  # named after the folder
    _write(data, {"scenes": {}}, "groundtruth_other.json")
    (data / "val").mkdir()
    with pytest.raises(InputError, match="several"):
        find_groundtruth(data / "val")
    _write(data / "learn", {"scenes": {}})
    assert find_groundtruth(data / "learn") == data / "learn" / "groundtruth.json"
    assert find_groundtruth(data / "learn" / "learn0.pcd") == data / "learn" / "groundtruth.json"
    explicit = _write(tmp_path, {"scenes": {}}, "mine.json")
    assert find_groundtruth(data / "learn", explicit) == explicit
    with pytest.raises(InputError, match="not found"):
        find_groundtruth(data / "learn", tmp_path / "missing.json")


def _organised_frame() -> Frame:
    h, w = 4, 5
    pts = np.ones((h * w, 3), np.float32)
    pts[:, 0] = np.arange(h * w)
    labels = np.zeros(h * w, np.int32)
    labels[[6, 7, 8]] = 20
    labels[[12, 13]] = 21
    labels[[15, 16]] = 30
    pts[13] = np.nan  # an invalid reading inside the object
    return Frame(points=pts, labels=labels, shape=(h, w), source="s0.pcd")


def test_gt_objects_indices_mask_bbox_centroid():
    frame = _organised_frame()
    gt = parse_groundtruth({"scenes": {"s0": {
        "objects": [{"name": "a", "mask_labels": [20, 21]}, {"name": "b", "mask_labels": [99]},
                    {"name": "c", "bbox": [0, 0, 1, 1], "centroid": [0, 0, 2]}],
        "unknown": [{"name": "u", "mask_labels": [30]}]}}})
    objs = gt_objects(frame, gt.scene("s0"))
    assert [o.name for o in objs] == ["a", "b", "c", "u"]
    a, b, c, u = objs
    np.testing.assert_array_equal(a.indices, [6, 7, 8, 12])  # the NaN point 13 is left out
    assert a.mask.shape == (4, 5) and a.mask.sum() == 4 and a.mask[1, 1] and not a.mask[2, 3]
    assert a.bbox == (1, 1, 3, 2)
    np.testing.assert_allclose(a.centroid, [np.mean([6, 7, 8, 12]), 1, 1])
    assert np.isfinite(frame.select(a.indices).points).all()
    assert b.n_points == 0 and b.centroid is None and b.bbox is None
    assert c.indices is None and c.mask is None and c.bbox == (0, 0, 1, 1) and c.distance_m == 2.0
    assert u.listed_unknown and not a.listed_unknown
    assert [o.name for o in gt_objects(frame, gt.scene("s0"), include_unknown=False)] == ["a", "b", "c"]


def test_gt_objects_unorganised_and_missing_labels():
    frame = _organised_frame().dropna()
    gt = parse_groundtruth({"scenes": {"s0": {"objects": [{"name": "a", "mask_labels": [30]}]}}})
    (obj,) = gt_objects(frame, gt.scene("s0"))
    assert obj.mask is None and obj.n_points == 2
    np.testing.assert_array_equal(frame.labels[obj.indices], [30, 30])
    frame.labels = None
    with pytest.raises(InputError, match="no label field"):
        gt_objects(frame, gt.scene("s0"))


def test_real_mosd_groundtruth(data_dir):
    from kinrec.io.pcd import read_pcd

    path = data_dir / "mosd" / "groundtruth_learn.json"
    gt = load_groundtruth(path)
    assert len(gt) == 45 and len(gt.names) == 16
    assert find_groundtruth(data_dir / "mosd" / "learn") == path
    frame = read_pcd(data_dir / "mosd" / "learn" / "learn30.pcd")
    objs = gt_objects(frame, gt.scene(frame.source))
    assert [o.name for o in objs] == [o.name for o in gt.scene("learn30").objects]
    for obj in objs:
        assert obj.n_points > 500
        labels = set(np.unique(frame.labels[obj.indices]).tolist())
        assert labels == set(obj.annotation.mask_labels)
        assert 0.3 < obj.distance_m < 2.0
        assert obj.mask.sum() == obj.n_points
