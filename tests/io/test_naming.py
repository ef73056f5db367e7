"""Accepted RGB-D file names, frame stems, "no scenes found", unique output stems, stale outputs."""

from __future__ import annotations

import numpy as np
import pytest
from rgbd_synthetic import CAM, expected_points, images, kinrec_camera, write_json, write_pair, write_png

from kinrec.errors import InputError
from kinrec.io import find_scenes, load_frame
from kinrec.io.naming import (
    PAIR_PATTERNS,
    accepted_names,
    frame_stem,
    is_auxiliary_image,
    no_scenes_error,
    output_stems,
    remove_stale_outputs,
)

# layout -> (colour file, depth file, folder holding camera.json, folder given to find_scenes, stem)
LAYOUTS = {
    "kinrec": ("f01_rgb.png", "f01_depth.png", ".", ".", "f01"),
    "dash": ("000002-color.png", "000002-depth.png", ".", ".", "000002"),
    "apc_dot": ("frame-000000.color.png", "frame-000000.depth.png", ".", ".", "frame-000000"),
    "bare_folder": ("scene_7/color.png", "scene_7/depth.png", "scene_7", "scene_7", "scene_7"),
    "washington_scenes": ("f01.png", "f01_depth.png", ".", ".", "f01"),
    "folders": ("rgb/000001.png", "depth/000001.png", ".", ".", "000001"),
    "color_folders": ("color/000001.png", "depth/000001.png", ".", ".", "000001"),
}


@pytest.mark.parametrize("layout", LAYOUTS)
def test_each_naming_form_reads_to_the_same_points(tmp_path, layout):
    color_name, depth_name, cam_dir, scan_dir, stem = LAYOUTS[layout]
    depth, color = images()
    write_pair(tmp_path / color_name, tmp_path / depth_name, depth, color)
    write_json(tmp_path / cam_dir / "camera.json", kinrec_camera())
    write_png(tmp_path / scan_dir / f"{stem}-label.png", np.ones((24, 32), np.uint8))  # beside, never a frame

    scenes = find_scenes(tmp_path / scan_dir)
    assert [p.resolve() for p in scenes] == [(tmp_path / color_name).resolve()]
    for given in (color_name, depth_name):
        frame = load_frame(tmp_path / given)
        np.testing.assert_allclose(frame.points, expected_points(depth / 1000.0), rtol=1e-6, atol=1e-7)
        np.testing.assert_array_equal(frame.colors, color.reshape(-1, 3))
        assert (frame.intrinsics.fx, frame.intrinsics.fy, frame.intrinsics.cx, frame.intrinsics.cy) == (
            CAM.fx, CAM.fy, CAM.cx, CAM.cy)
        assert frame_stem(tmp_path / given) == stem


def test_bop_layout_with_jpg_colour_is_found(tmp_path):
    depth, color = images()
    write_pair(tmp_path / "rgb" / "000003.jpg", tmp_path / "depth" / "000003.png", depth, color)
    write_json(tmp_path / "scene_camera.json", {"3": {"cam_K": [40, 0, 15.5, 0, 42, 11.5, 0, 0, 1],
                                                      "depth_scale": 1.0}})
    (scene,) = find_scenes(tmp_path)
    assert scene.name == "000003.jpg"
    frame = load_frame(scene)
    np.testing.assert_allclose(frame.points, expected_points(depth / 1000.0), rtol=1e-6, atol=1e-7)


def test_recursive_scan_skips_label_and_mask_folders(tmp_path):
    depth, color = images()
    write_pair(tmp_path / "s" / "rgb" / "000001.png", tmp_path / "s" / "depth" / "000001.png", depth, color)
    for aux in ("mask_visib/000001_000000.png", "label/000001.png", "labels/000001.png"):
        write_png(tmp_path / "s" / aux, np.ones((24, 32), np.uint8))
    write_json(tmp_path / "camera.json", kinrec_camera())
    assert [p.name for p in find_scenes(tmp_path, recursive=True)] == ["000001.png"]


@pytest.mark.parametrize("name, aux", [
    ("000001-label.png", True), ("a_mask_mug.png", True), ("label.png", True), ("x_labels.png", True),
    ("x_overlay.png", True), ("000001-color.png", False), ("scene_masked.png", False),
    ("apple_1_1_1_maskcrop.png", False),
])
def test_auxiliary_images(name, aux):
    assert is_auxiliary_image(name) is aux


def test_no_scenes_message_lists_every_pattern(tmp_path):
    (tmp_path / "notes.txt").write_text("x")
    assert find_scenes(tmp_path) == []
    message = str(no_scenes_error([tmp_path]))
    assert str(tmp_path) in message and "\n" not in message
    for pattern in PAIR_PATTERNS:
        assert pattern.color.replace("{stem}", "<stem>") in message
    assert "rgb/<name>.png + depth/<name>.png" in message and "<name>.pcd" in message
    assert len(accepted_names()) == len(PAIR_PATTERNS) + 4


def test_colliding_stems_get_their_folders(tmp_path):
    paths = [tmp_path / "a" / "000002-color.png", tmp_path / "b" / "000002-color.png", tmp_path / "c" / "x.pcd"]
    assert output_stems(paths, by_frame=True) == [("a_000002", True), ("b_000002", True), ("x", False)]
    assert output_stems(paths)[:2] == [("a_000002-color", True), ("b_000002-color", True)]
    # Same parent name one level up: the next folder tells them apart; rgb/ says nothing.
    deep = [tmp_path / "s1" / "rgb" / "000001.png", tmp_path / "s2" / "rgb" / "000001.png"]
    assert [s for s, _ in output_stems(deep, by_frame=True)] == ["s1_000001", "s2_000001"]
    assert output_stems([paths[2], paths[2]]) == [("x", False), ("x_2", True)]


def _one_object(frame, pixels: np.ndarray):  # noqa: ANN001, ANN202 - a Segmentation with one object
    from kinrec.segment.types import SceneObject, Segmentation

    pts = frame.points[pixels]
    obj = SceneObject(index=0, indices=pixels, points=pts, colors=frame.colors[pixels],
                      centroid=pts.mean(axis=0).astype(np.float64), size=np.zeros(3))
    return Segmentation(tables=[], objects=[obj], method="test")


def test_colliding_stems_keep_both_outputs(tmp_path):
    from kinrec.segment.export import write_outputs

    scenes = []
    for folder, seed in (("a", 0), ("b", 1)):
        depth, color = images(seed)
        scenes.append(write_pair(tmp_path / folder / "000002-color.png", tmp_path / folder / "000002-depth.png",
                                 depth, color))
        write_json(tmp_path / folder / "camera.json", kinrec_camera())
    out = tmp_path / "out"
    for path, (stem, _) in zip(scenes, output_stems(scenes, by_frame=True)):
        frame = load_frame(path)
        write_outputs(frame, _one_object(frame, np.flatnonzero(frame.finite_mask)[:50]), out, stem)
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(f"{s}_{kind}" for s in ("a_000002", "b_000002")
                           for kind in ("object0.pcd", "labels.png", "overlay.png"))


def test_stale_outputs_of_a_stem_are_removed_and_others_kept(tmp_path):
    mine = [f"s_object{i}.pcd" for i in range(10)] + ["s_labels.png", "s_overlay.png"]
    others = ["s_b_object0.pcd", "s_b_labels.png", "s.pcd", "notes.txt", "s_object0.pcd.bak"]
    for name in mine + others:
        (tmp_path / name).write_text("x")
    removed = remove_stale_outputs(tmp_path, "s")
    assert sorted(p.name for p in removed) == sorted(mine)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(others)
    assert remove_stale_outputs(tmp_path / "missing", "s") == []


def test_a_name_of_no_pattern_is_one_line(tmp_path):
    with pytest.raises(InputError) as info:
        load_frame(tmp_path / "nothing.png")
    assert "\n" not in str(info.value)
    depth, color = images()
    write_png(tmp_path / "lonely-color.png", color)
    with pytest.raises(InputError, match="lonely-depth.png"):
        load_frame(tmp_path / "lonely-color.png")
    assert CAM.fx == 40.0
