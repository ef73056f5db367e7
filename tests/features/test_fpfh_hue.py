"""Hue histogram and the FPFH+hue descriptor (RoboCup thesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.features import FPFH_HUE_SIZE, fpfh_hue, hue_histogram, vfh


@pytest.fixture(scope="module")
def milk_colors(exactness_dirs):
    from kinrec.io.pcd import read_pcd

    frame = read_pcd(exactness_dirs[0] / "pcl_samples" / "milk_color.pcd", drop_nan=True)
    assert frame.colors is not None
    return frame.colors


def test_pure_hues_and_weights():
    colors = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [128, 128, 128], [10, 0, 0]], np.uint8)
    h = hue_histogram(colors, normalize_to=0)
    # red 0 deg -> bin 0, green 120 -> bin 40, blue 240 -> bin 80, weight S = 1; grey S = 0;
    # the dark red (V = 10/255 < 0.1) is skipped
    np.testing.assert_allclose(h[[0, 40, 80]], 1.0, rtol=1e-6)
    assert h.sum() == pytest.approx(3.0)
    assert hue_histogram(colors).sum() == pytest.approx(100.0)
    # half-saturated colour votes with weight 1/2
    assert hue_histogram(np.array([[255, 128, 128]], np.uint8), normalize_to=0)[0] == pytest.approx(
        0.498, abs=0.01)
    assert not hue_histogram(np.array([[90, 90, 90]], np.uint8)).any()
    assert not hue_histogram(np.zeros((0, 3), np.uint8)).any()


def test_real_view_hues(milk_colors):
    h = hue_histogram(milk_colors)
    assert h.shape == (120,) and h.dtype == np.float32
    assert h.sum() == pytest.approx(100.0, abs=1e-3)


@settings(max_examples=20, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31), scale=st.floats(0.5, 1.0))
def test_hue_histogram_invariances(milk_colors, seed, scale):
    perm = np.random.default_rng(seed).permutation(len(milk_colors))
    a = hue_histogram(milk_colors)
    np.testing.assert_allclose(hue_histogram(milk_colors[perm]), a, atol=1e-3)
    # intensity scaling keeps H and S (up to the uint8 rounding); keep V above the threshold
    bright = milk_colors[milk_colors.max(axis=1) >= 128]
    scaled = np.round(bright.astype(np.float64) * scale).astype(np.uint8)
    hb, hs = hue_histogram(bright), hue_histogram(scaled)
    assert np.abs(hb - hs).sum() < 0.25 * 200  # most mass stays in place despite 8-bit rounding


def test_fpfh_hue_layout(one_view, milk_colors):
    v = vfh(*one_view.normal_set("file_normals"))
    d = fpfh_hue(v, milk_colors)
    assert d.shape == (FPFH_HUE_SIZE,) and d.dtype == np.float32
    np.testing.assert_array_equal(d[:135], v[:135])
    np.testing.assert_array_equal(d[135:], hue_histogram(milk_colors))
    for block in (slice(0, 45), slice(45, 90), slice(90, 135), slice(135, 255)):
        assert d[block].sum() == pytest.approx(100.0, abs=0.05)
    with pytest.raises(ValueError):
        fpfh_hue(v[:300], milk_colors)
    with pytest.raises(ValueError):
        fpfh_hue(v, milk_colors, bins=60)


@settings(max_examples=10, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31), shift=st.tuples(*[st.floats(-0.5, 0.5)] * 3))
def test_fpfh_hue_invariant_to_translation_and_order(one_view, seed, shift):
    pts, nrm = one_view.normal_set("file_normals")
    rng = np.random.default_rng(seed)
    colors = rng.integers(0, 256, (len(pts), 3)).astype(np.uint8)
    idx = rng.choice(len(pts), 800, replace=False)
    pts, nrm, colors = pts[idx], nrm[idx], colors[idx]
    t = np.asarray(shift, np.float32)
    perm = rng.permutation(len(pts))
    a = fpfh_hue(vfh(pts, nrm), colors)
    # the viewpoint moves with the points: VFH's viewpoint block only sees vp - centroid
    b = fpfh_hue(vfh(pts[perm] + t, nrm[perm], viewpoint=t), colors[perm])
    assert np.count_nonzero(np.abs(a - b) > 1e-3) <= 6
    np.testing.assert_allclose(a[135:], b[135:], atol=1e-3)
