"""Depth-unit plausibility: a wrong unit warns with the likely fix (an error when strict), the right one segments."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rgbd_synthetic import depth_units, kinrec_camera, table_scene, write_json, write_pair

from kinrec.errors import InputError
from kinrec.io import load_frame
from kinrec.io.depth_check import DepthUnitWarning, check_depth_units, likely_scale

BOX = ((-0.05, -0.05, 0.0), (0.05, 0.05, 0.12))


def _scene_files(tmp_path, scale: float, camera_scale: float | None = None):  # noqa: ANN202
    depth_m, color, _, intr = table_scene([BOX])
    write_pair(tmp_path / "s_rgb.png", tmp_path / "s_depth.png", depth_units(depth_m, scale), color)
    camera = kinrec_camera(intr)
    del camera["depth_scale"]
    if camera_scale is not None:
        camera["depth_scale"] = camera_scale
    write_json(tmp_path / "camera.json", camera)
    return tmp_path / "s_rgb.png"


def test_tenth_mm_depth_without_a_scale_warns_and_with_it_segments(tmp_path):
    from kinrec.segment import segment

    path = _scene_files(tmp_path, 0.0001)
    with pytest.warns(DepthUnitWarning) as record:
        frame = load_frame(path)
    (message,) = [str(w.message) for w in record if w.category is DepthUnitWarning]
    assert "s_depth.png" in message and "\n" not in message
    assert "assuming 1 mm per unit" in message and "try --depth-scale 0.0001" in message
    assert "median depth 8.66 m" in message  # the scene's 0.866 m read 10x too far
    assert segment(frame, "plane").objects == []  # the silent failure the warning is for

    with warnings.catch_warnings():
        warnings.simplefilter("error", DepthUnitWarning)
        frame = load_frame(path, depth_scale=0.0001)
    seg = segment(frame, "plane")
    assert len(seg.tables) == 1 and len(seg.objects) == 1
    assert seg.objects[0].size[2] == pytest.approx(0.12, abs=0.02)


def test_strict_makes_the_warning_an_error(tmp_path):
    path = _scene_files(tmp_path, 0.0001)
    with pytest.raises(InputError) as info:
        load_frame(path, strict=True)
    assert "s_depth.png" in str(info.value) and "--depth-scale 0.0001" in str(info.value)
    load_frame(path, strict=True, depth_scale=0.0001)  # the right unit passes strict mode


def test_the_camera_files_unit_is_used(tmp_path):
    path = _scene_files(tmp_path, 0.0001, camera_scale=0.0001)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DepthUnitWarning)
        frame = load_frame(path, strict=True)
    assert np.nanmedian(frame.points[:, 2]) == pytest.approx(0.866, abs=0.001)


@pytest.mark.parametrize("true_scale, assumed, suggested", [
    (0.0001, 0.001, 0.0001),     # YCB-Video 0.1 mm read as mm
    (0.001, 0.0001, 0.001),      # mm read as 0.1 mm
    (0.01, 0.001, 0.01),         # cm read as mm
])
def test_suggestions(true_scale, assumed, suggested):
    depth = np.full((10, 10), round(0.9 / true_scale), dtype=np.uint16)
    depth[0, 0] = 0
    with pytest.warns(DepthUnitWarning, match=f"--depth-scale {suggested:g}"):
        check_depth_units(depth, assumed, "d.png")


def test_bit_shifted_depth_is_recognised():
    rng = np.random.default_rng(0)
    mm = rng.integers(700, 1100, size=(20, 20)).astype(np.uint16)
    fix = r"1/8 mm \(depth shifted left by 3 bits\) units: try --depth-scale 0.000125"
    with pytest.warns(DepthUnitWarning, match=fix):
        check_depth_units(mm << 3, 0.001, "d.png")


def test_plausible_or_empty_depth_says_nothing():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check_depth_units(np.full((4, 4), 900, np.uint16), 0.001) is None
        assert check_depth_units(np.zeros((4, 4), np.uint16), 0.001) is None


@settings(max_examples=50, deadline=None)
@given(st.floats(0.31, 2.99))
def test_tenth_mm_read_as_mm_is_always_recovered(median_m):
    units = round(median_m / 0.0001)
    assert likely_scale(units)[0] == 0.0001
