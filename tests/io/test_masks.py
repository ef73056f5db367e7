"""Masks from PNGs: instance-label images as Frame.labels, BOP mask_visib, one mask per object, boxes;
and an annotated RGB-D dataset with instance-label PNGs trained and evaluated end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest
from rgbd_synthetic import (
    depth_units,
    images,
    kinrec_camera,
    table_scene,
    write_json,
    write_pair,
    write_png,
)

from kinrec.errors import InputError
from kinrec.io import find_scenes, load_frame
from kinrec.io.masks import mask_bbox, read_label_image, read_mask_image


def _labels(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, 4, size=(24, 32)).astype(np.uint16) * 300  # 16-bit values beyond 255


@pytest.mark.parametrize("label_name", ["000001-label.png", "000001_label.png", "000001.label.png"])
def test_instance_label_png_beside_the_frame_becomes_labels(tmp_path, label_name):
    depth, color = images()
    write_pair(tmp_path / "000001-color.png", tmp_path / "000001-depth.png", depth, color)
    write_json(tmp_path / "camera.json", kinrec_camera())
    labels = _labels()
    write_png(tmp_path / label_name, labels)
    frame = load_frame(tmp_path / "000001-color.png")
    np.testing.assert_array_equal(frame.labels, labels.reshape(-1).astype(np.int32))
    assert frame.meta["label_path"] == tmp_path / label_name
    assert [p.name for p in find_scenes(tmp_path)] == ["000001-color.png"]


def test_label_folder_and_bop_mask_visib(tmp_path):
    depth, color = images()
    labels = _labels(1)
    write_pair(tmp_path / "a" / "rgb" / "000004.png", tmp_path / "a" / "depth" / "000004.png", depth, color)
    write_png(tmp_path / "a" / "label" / "000004.png", (labels // 300).astype(np.uint8))
    write_json(tmp_path / "camera.json", kinrec_camera())
    assert np.array_equal(load_frame(tmp_path / "a" / "rgb" / "000004.png").labels, (labels // 300).reshape(-1))

    write_pair(tmp_path / "b" / "rgb" / "000004.png", tmp_path / "b" / "depth" / "000004.png", depth, color)
    first, second = np.zeros((24, 32), np.uint8), np.zeros((24, 32), np.uint8)
    first[2:10, 3:12] = 255
    second[8:20, 10:30] = 255  # overlaps the first: the first keeps the shared pixels
    write_png(tmp_path / "b" / "mask_visib" / "000004_000000.png", first)
    write_png(tmp_path / "b" / "mask_visib" / "000004_000001.png", second)
    write_png(tmp_path / "b" / "mask_visib" / "000005_000000.png", second)  # another frame's
    frame = load_frame(tmp_path / "b" / "rgb" / "000004.png")
    got = frame.image(frame.labels)
    assert np.array_equal(got == 1, first > 0)
    assert np.array_equal(got == 2, (second > 0) & (first == 0))
    assert find_scenes(tmp_path, recursive=True) == [tmp_path / "a" / "rgb" / "000004.png",
                                                     tmp_path / "b" / "rgb" / "000004.png"]


def test_mask_images_and_boxes(tmp_path):
    mask = np.zeros((24, 32), np.uint8)
    mask[5:9, 7:20] = 1
    path = write_png(tmp_path / "m.png", mask)
    got = read_mask_image(path, (24, 32))
    assert got.dtype == bool and got.sum() == 4 * 13 and mask_bbox(got) == (7, 5, 19, 8)
    assert mask_bbox(np.zeros((3, 3), bool)) is None
    with pytest.raises(InputError, match="32x24 but the frame is 30x20"):
        read_mask_image(path, (20, 30))
    write_png(tmp_path / "rgb_label.png", np.dstack([mask, mask * 2, mask]))
    with pytest.raises(InputError, match="different channels"):
        read_label_image(tmp_path / "rgb_label.png")


def test_groundtruth_object_with_a_mask_file(tmp_path):
    from kinrec.io.groundtruth import gt_objects, load_groundtruth

    depth, color = images()
    write_pair(tmp_path / "s1.png", tmp_path / "s1_depth.png", depth, color)
    write_json(tmp_path / "camera.json", kinrec_camera())
    mask = np.zeros((24, 32), np.uint8)
    mask[4:12, 6:16] = 255
    write_png(tmp_path / "masks" / "s1_mug.png", mask)
    gt_path = write_json(tmp_path / "groundtruth.json",
                         {"scenes": {"s1": {"objects": [{"name": "mug", "mask": "masks/s1_mug.png"}]}}})
    gt = load_groundtruth(gt_path)
    frame = load_frame(tmp_path / "s1.png")
    (obj,) = gt_objects(frame, gt.scene("s1"))
    expected = (mask.reshape(-1) > 0) & (depth.reshape(-1) > 0)
    assert np.array_equal(obj.indices, np.flatnonzero(expected)) and obj.bbox is not None
    np.testing.assert_allclose(obj.centroid, frame.points[expected].mean(axis=0), rtol=1e-5)
    bad = write_json(tmp_path / "gt_bad.json", {"scenes": {"s1": {"objects": [{"name": "x", "mask": "nope.png"}]}}})
    with pytest.raises(InputError, match=r"scenes.s1.objects\[0\].mask"):
        load_groundtruth(bad)


# --------------------------------------------------------------------------- end to end

TALL = ((-0.03, -0.03, 0.0), (0.03, 0.03, 0.16))
FLAT = ((-0.07, -0.04, 0.0), (0.07, 0.04, 0.05))


def _shift(box, dx, dy):  # noqa: ANN001, ANN202
    (x0, y0, z0), (x1, y1, z1) = box
    return (x0 + dx, y0 + dy, z0), (x1 + dx, y1 + dy, z1)


def _annotated_dataset(root, n_scenes: int = 4):  # noqa: ANN001, ANN202
    """Scenes ``sceneNN.png`` + ``_depth.png`` (0.1 mm units, camera.json says so) + ``_label.png``
    (1 table, 2 + k object k) and a groundtruth.json naming the label values."""
    scenes = {}
    for i in range(n_scenes):
        side = 0.12 if i % 2 else -0.12
        boxes = [_shift(TALL, side, 0.02 * i), _shift(FLAT, -side, -0.03)]
        depth_m, color, labels, intr = table_scene(boxes)
        stem = f"scene{i:02d}"
        write_pair(root / f"{stem}.png", root / f"{stem}_depth.png", depth_units(depth_m, 0.0001), color)
        write_png(root / f"{stem}_label.png", labels.astype(np.uint8))
        scenes[stem] = {"objects": [{"name": "tall_box", "category": "box", "mask_labels": [2]},
                                    {"name": "flat_box", "category": "box", "mask_labels": [3]}],
                        "table_labels": [1]}
    write_json(root / "camera.json", {**kinrec_camera(intr), "depth_scale": 0.0001})
    write_json(root / "groundtruth.json", {"scenes": scenes})
    return root


def test_annotated_rgbd_dataset_with_label_pngs_trains_and_evaluates(tmp_path):
    from kinrec.evaluate.runner import EvalOptions, evaluate_dataset
    from kinrec.evaluate.splits import parse_split
    from kinrec.recognize.training import describe_jobs, jobs_from_groundtruth

    root = _annotated_dataset(tmp_path / "ds")
    jobs = jobs_from_groundtruth(root / "groundtruth.json", root)
    result = describe_jobs(jobs)
    assert result.skipped == []
    assert sorted(r.name for r in result.records) == ["flat_box"] * 4 + ["tall_box"] * 4
    heights = {r.name: float(r.size[2]) for r in result.records}
    assert heights["tall_box"] == pytest.approx(0.16, abs=0.02) and heights["flat_box"] == pytest.approx(0.05, abs=0.02)

    run = evaluate_dataset(root, options=EvalOptions(split=parse_split("leave-one-scene-out")))
    assert run.n_frames == 4 and run.n_folds == 4
    assert sorted(t.name for t in run.truths) == ["flat_box"] * 4 + ["tall_box"] * 4
    assert all(t.known for t in run.truths)  # every fold trained on both objects from the other scenes
    found = [t for t in run.truths if t.detection is not None]
    assert len(found) == 8, json.dumps(run.notes)  # each object segmented and matched to its mask
    assert sum(t.correct for t in found) >= 6, [(t.name, t.predicted) for t in found]


def _segmented_masks(frame):  # noqa: ANN001, ANN202 - kinrec's table-top segmentation as pixel masks
    from kinrec.segment import segment

    masks = []
    for obj in segment(frame).objects:
        mask = np.zeros(frame.shape, dtype=bool)
        mask.flat[obj.indices] = True
        masks.append(mask)
    return masks


def test_box_only_ground_truth_is_the_segmented_object_in_the_box(tmp_path):
    from kinrec.io.groundtruth import gt_objects, load_groundtruth
    from kinrec.io.masks import mask_bbox

    root = _annotated_dataset(tmp_path / "ds", n_scenes=1)
    gt = json.loads((root / "groundtruth.json").read_text())
    labels = read_label_image(root / "scene00_label.png")
    truth_masks = {}
    for obj in gt["scenes"]["scene00"]["objects"]:
        value = obj.pop("mask_labels")[0]
        truth_masks[obj["name"]] = labels == value
        obj["bbox"] = list(mask_bbox(labels == value))
    write_json(root / "groundtruth.json", gt)

    loaded = load_groundtruth(root / "groundtruth.json")
    frame = load_frame(root / "scene00.png")
    assert all(o.indices is None for o in gt_objects(frame, loaded.scene("scene00")))  # the box alone
    for obj in gt_objects(frame, loaded.scene("scene00"), object_masks=_segmented_masks):
        truth = truth_masks[obj.name] & frame.image(frame.finite_mask)
        iou = (obj.mask & truth).sum() / (obj.mask | truth).sum()
        assert iou > 0.9, (obj.name, iou)
        assert len(obj.indices) == obj.mask.sum() and obj.centroid is not None


def test_ground_truth_scenes_are_found_by_frame_stem():
    from kinrec.io.groundtruth import parse_groundtruth

    gt = parse_groundtruth({"scenes": {"000002": {"objects": []}, "learn3": {"objects": []}}})
    for key in ("000002", "000002-color", "000002-color.png", "000002_rgb", "000002.color.png", "d/000002-depth.png"):
        assert gt.scene(key) is gt.scenes["000002"], key
    assert gt.scene("learn3.pcd") is gt.scenes["learn3"] and gt.scene("other") is None
