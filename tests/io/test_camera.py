"""Camera files of every accepted form read to the same intrinsics and points; search; defaults; hostile input."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.io
from hypothesis import given, settings
from hypothesis import strategies as st
from rgbd_synthetic import CAM, H, W, expected_points, images, kinrec_camera, write_json, write_pair

from kinrec.errors import InputError
from kinrec.frame import Intrinsics
from kinrec.io import load_frame
from kinrec.io.camera import (
    DefaultIntrinsicsWarning,
    camera_from_mapping,
    check_depth_scale,
    default_intrinsics,
    parse_intrinsics,
    read_camera_file,
)

FX, FY, CX, CY = CAM.fx, CAM.fy, CAM.cx, CAM.cy
ROW_MAJOR = [FX, 0, CX, 0, FY, CY, 0, 0, 1]
COLUMN_MAJOR = [FX, 0, 0, 0, FY, 0, CX, CY, 1]

ROS_MESSAGE = f"""header:
  seq: 0
  frame_id: camera_rgb_optical_frame
height: {H}
width: {W}
distortion_model: "plumb_bob"
D: [0.0, 0.0, 0.0, 0.0, 0.0]
K: {ROW_MAJOR}
R: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
---
"""
ROS_CALIBRATION = f"""image_width: {W}
image_height: {H}
camera_name: rgb_A00362
camera_matrix:
  rows: 3
  cols: 3
  data: {ROW_MAJOR}
distortion_model: plumb_bob
"""

# form -> (file name, contents as JSON object or YAML text, depth units per mm)
FORMS = {
    "kinrec": ("camera.json", kinrec_camera(), 1),
    "kinrec_K": ("camera.json", {"K": [ROW_MAJOR[0:3], ROW_MAJOR[3:6], ROW_MAJOR[6:9]]}, 1),
    "nvlabs": ("camera_params.json", {"fx": FX, "fy": FY, "x_offset": CX, "y_offset": CY, "img_width": W,
                                      "img_height": H}, 1),
    "realsense": ("intrinsics.json", {"width": W, "height": H, "ppx": CX, "ppy": CY, "fx": FX, "fy": FY,
                                      "model": "brown_conrady", "coeffs": [0, 0, 0, 0, 0], "depth_scale": 0.001}, 1),
    "open3d": ("intrinsics.json", {"width": W, "height": H, "intrinsic_matrix": COLUMN_MAJOR}, 1),
    "cam_K_bop_mm": ("camera.json", {"cam_K": ROW_MAJOR, "depth_scale": 1.0}, 1),
    "bop_camera_json_0.1mm": ("camera.json", {"cx": CX, "cy": CY, "depth_scale": 0.1, "fx": FX, "fy": FY,
                                              "height": H, "width": W}, 10),
    "factor_depth_0.1mm": ("camera_params.json", {"K": ROW_MAJOR, "factor_depth": 10000}, 10),
    "ros_message": ("camera_info.yaml", ROS_MESSAGE, 1),
    "ros_calibration": ("camera_info.yaml", ROS_CALIBRATION, 1),
}


@pytest.mark.parametrize("form", FORMS)
def test_each_camera_form_reads_to_the_same_intrinsics_and_points(tmp_path, form):
    name, contents, units_per_mm = FORMS[form]
    depth, color = images()
    write_pair(tmp_path / "f_rgb.png", tmp_path / "f_depth.png", depth * units_per_mm, color)
    if isinstance(contents, str):
        (tmp_path / name).write_text(contents)
    else:
        write_json(tmp_path / name, contents)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # neither a default-intrinsics nor a depth-unit warning
        frame = load_frame(tmp_path / "f_rgb.png")
    i = frame.intrinsics
    assert (i.fx, i.fy, i.cx, i.cy, i.width, i.height) == (FX, FY, CX, CY, W, H)
    assert frame.meta["depth_scale"] == pytest.approx(0.001 / units_per_mm)
    np.testing.assert_allclose(frame.points, expected_points(depth / 1000.0), rtol=1e-6, atol=1e-7)


def test_meta_mat_with_intrinsic_matrix_and_factor_depth(tmp_path):
    depth, color = images()
    write_pair(tmp_path / "000001-color.png", tmp_path / "000001-depth.png", depth * 10, color)
    k = np.array(ROW_MAJOR, dtype=np.float64).reshape(3, 3)
    scipy.io.savemat(tmp_path / "000001-meta.mat", {"intrinsic_matrix": k, "factor_depth": np.array([[10000.0]]),
                                                     "cls_indexes": np.array([[1]])})
    frame = load_frame(tmp_path / "000001-color.png")
    assert frame.meta["camera_form"] == "mat" and frame.meta["depth_scale"] == pytest.approx(1e-4)
    assert (frame.intrinsics.fx, frame.intrinsics.fy, frame.intrinsics.cx) == (FX, FY, CX)
    np.testing.assert_allclose(frame.points, expected_points(depth / 1000.0), rtol=1e-6, atol=1e-7)


def test_bop_scene_camera_picks_the_frame(tmp_path):
    depth, color = images()
    write_pair(tmp_path / "rgb" / "000007.png", tmp_path / "depth" / "000007.png", depth * 10, color)
    write_json(tmp_path / "scene_camera.json", {
        "0": {"cam_K": [1, 0, 1, 0, 1, 1, 0, 0, 1], "depth_scale": 1.0},
        "7": {"cam_K": ROW_MAJOR, "depth_scale": 0.1, "cam_R_w2c": [1, 0, 0, 0, 1, 0, 0, 0, 1]}})
    frame = load_frame(tmp_path / "depth" / "000007.png")
    assert frame.meta["camera_form"] == "bop" and frame.intrinsics.fx == FX
    np.testing.assert_allclose(frame.points, expected_points(depth / 1000.0), rtol=1e-6, atol=1e-7)
    with pytest.raises(InputError, match="no entry for frame 3"):
        read_camera_file(tmp_path / "scene_camera.json", frame_id=3)


def test_camera_file_at_the_dataset_root_is_found_from_object_folders(tmp_path):
    depth, color = images()
    write_pair(tmp_path / "mug" / "view1_rgb.png", tmp_path / "mug" / "view1_depth.png", depth, color)
    write_pair(tmp_path / "cat" / "inst" / "rgb" / "1.png", tmp_path / "cat" / "inst" / "depth" / "1.png", depth, color)
    write_json(tmp_path / "camera_params.json", {"fx": FX, "fy": FY, "x_offset": CX, "y_offset": CY})
    for path in (tmp_path / "mug" / "view1_rgb.png", tmp_path / "cat" / "inst" / "rgb" / "1.png"):
        frame = load_frame(path)
        assert frame.meta["camera_file"] == tmp_path / "camera_params.json" and frame.intrinsics.fy == FY
    # A nearer camera file wins; root stops the search.
    write_json(tmp_path / "mug" / "camera.json", kinrec_camera(Intrinsics(50.0, 50.0, 16.0, 12.0)))
    assert load_frame(tmp_path / "mug" / "view1_rgb.png").intrinsics.fx == 50.0
    with pytest.warns(DefaultIntrinsicsWarning):
        load_frame(tmp_path / "cat" / "inst" / "rgb" / "1.png", root=tmp_path / "cat")


def test_explicit_intrinsics_and_camera_file_win(tmp_path):
    depth, color = images()
    write_pair(tmp_path / "f_rgb.png", tmp_path / "f_depth.png", depth, color)
    write_json(tmp_path / "camera.json", kinrec_camera(Intrinsics(99.0, 99.0, 1.0, 1.0)))
    other = write_json(tmp_path / "elsewhere" / "cam.json", kinrec_camera())
    for frame in (load_frame(tmp_path / "f_rgb.png", intrinsics=f"{FX},{FY},{CX},{CY}"),
                  load_frame(tmp_path / "f_rgb.png", intrinsics=Intrinsics(FX, FY, CX, CY, 0, 0)),
                  load_frame(tmp_path / "f_rgb.png", camera=other)):
        assert (frame.intrinsics.fx, frame.intrinsics.cy, frame.intrinsics.width) == (FX, CY, W)
        np.testing.assert_allclose(frame.points, expected_points(depth / 1000.0), rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("size, expected", [((640, 480), (525.0, 319.5, 239.5)), ((1280, 720), (1050.0, 639.5, 359.5)),
                                            ((320, 240), (262.5, 159.5, 119.5))])
def test_defaults_keep_square_pixels_and_say_the_values(tmp_path, size, expected):
    w, h = size
    intr = default_intrinsics(w, h)
    assert (intr.fx, intr.cx, intr.cy) == expected and intr.fy == intr.fx
    depth = np.full((h, w), 800, np.uint16)
    write_pair(tmp_path / "f_rgb.png", tmp_path / "f_depth.png", depth, np.zeros((h, w, 3), np.uint8))
    with pytest.warns(DefaultIntrinsicsWarning, match=f"fx=fy={expected[0]:g}, cx={expected[1]:g}") as record:
        frame = load_frame(tmp_path / "f_rgb.png")
    assert "\n" not in str(record[0].message) and "--intrinsics" in str(record[0].message)
    assert frame.intrinsics.fx == frame.intrinsics.fy == expected[0]


@pytest.mark.parametrize("text", ["1,2,3", "a,b,c,d", "0,1,2,3", "1e308,1,1,1", "nan,1,1,1", ""])
def test_bad_intrinsics_option(text):
    with pytest.raises(InputError) as info:
        parse_intrinsics(text)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "abc", "5"])
def test_bad_depth_scale_option(value):
    with pytest.raises(InputError, match="--depth-scale"):
        check_depth_scale(value)


def test_unknown_key_set_lists_the_accepted_forms(tmp_path):
    path = write_json(tmp_path / "camera.json", {"focal": 500, "center": [1, 2]})
    with pytest.raises(InputError) as info:
        read_camera_file(path)
    text = str(info.value)
    assert "focal" in text and "x_offset" in text and "intrinsic_matrix" in text and "factor_depth" in text


def test_a_column_major_matrix_under_a_row_major_key_is_refused(tmp_path):
    path = write_json(tmp_path / "camera.json", {"K": COLUMN_MAJOR})
    with pytest.raises(InputError, match="row-major is not a camera matrix"):
        read_camera_file(path)


HOSTILE = {
    "deep_json": ("camera.json", '{"fx": ' + "[" * 100_000 + "]" * 100_000 + "}", "nested too deeply"),
    "deep_json_K": ("camera.json", '{"K": ' + "[" * 100_000 + "1" + "]" * 100_000 + "}", "nested too deeply"),
    "huge_int": ("camera.json", '{"fx": 1' + "0" * 400 + ', "fy": 1, "cx": 1, "cy": 1}', "too large"),
    "giant_int_literal": ("camera.json", '{"fx": 1' + "0" * 5000 + ', "fy": 1, "cx": 1, "cy": 1}', "number"),
    "inf_float": ("camera.json", '{"fx": 1e400, "fy": 1, "cx": 1, "cy": 1}', "finite"),
    "fx_1e308": ("camera.json", '{"fx": 1e308, "fy": 500, "cx": 1, "cy": 1}', "plausible"),
    "nan": ("camera.json", '{"fx": NaN, "fy": 500, "cx": 1, "cy": 1}', "finite"),
    "nan_in_K": ("camera.json", '{"K": [500, 0, NaN, 0, 500, 1, 0, 0, 1]}', "finite"),
    "huge_width": ("camera.json", '{"fx": 5, "fy": 5, "cx": 1, "cy": 1, "width": 1e300, "height": 2}', "plausible"),
    "bool_fx": ("camera.json", '{"fx": true, "fy": 5, "cx": 1, "cy": 1}', "number"),
    "depth_scale_nan": ("camera.json", '{"fx": 5, "fy": 5, "cx": 1, "cy": 1, "depth_scale": NaN}', "finite"),
    "factor_zero": ("camera.json", '{"fx": 5, "fy": 5, "cx": 1, "cy": 1, "factor_depth": 0}', "factor_depth"),
    "deep_yaml": ("camera_info.yaml", "K: " + "[" * 100_000 + "]" * 100_000 + "\n", "nested too deeply"),
    "yaml_nan": ("camera_info.yaml", "K: [.nan, 0, 1, 0, 5, 1, 0, 0, 1]\n", "finite"),
    "bad_yaml": ("camera_info.yaml", "K: [1, 2\n  - x: {", "YAML"),
    "binary_mat": ("meta.mat", "\x00\x01garbage" * 10, "MATLAB"),
}


@pytest.mark.parametrize("case", HOSTILE)
def test_hostile_camera_files_give_one_line(tmp_path, case):
    name, text, words = HOSTILE[case]
    depth, color = images()
    write_pair(tmp_path / "f_rgb.png", tmp_path / "f_depth.png", depth, color)
    (tmp_path / name).write_text(text)
    with pytest.raises(InputError) as info:
        load_frame(tmp_path / "f_rgb.png")
    message = str(info.value)
    assert name in message and "\n" not in message and len(message) < 600, message
    assert words in message, message


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(st.sampled_from(["fx", "fy", "cx", "cy", "K", "cam_K", "width", "height", "depth_scale",
                                        "factor_depth", "x_offset", "y_offset", "intrinsic_matrix", "depth"]),
                       st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=3),
                                    lambda c: st.lists(c, max_size=9) | st.dictionaries(st.text(max_size=3), c,
                                                                                         max_size=3),
                                    max_leaves=12), max_size=8))
def test_any_mapping_reads_or_gives_an_input_error(obj):
    try:
        params = camera_from_mapping(obj)
    except InputError as exc:
        assert "\n" not in str(exc)
        return
    i = params.depth
    assert all(np.isfinite([i.fx, i.fy, i.cx, i.cy])) and i.fx > 0 and i.fy > 0
