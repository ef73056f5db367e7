"""The Kinect v1 sensor model: disparity steps of the right size, seeded, holes where the papers put them."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.render.noise import KinectNoise, apply_kinect_noise, axial_sigma, quantise_depth


@settings(max_examples=40, deadline=None)
@given(st.floats(0.5, 3.5))
def test_quantisation_step_grows_with_the_square_of_depth(z):
    steps = np.unique(quantise_depth(np.linspace(z - 0.02, z + 0.02, 4001, dtype=np.float32)))
    step = np.median(np.diff(steps))
    # Khoshelham & Elberink 2012: dz = z^2 / (8 f b) ~ 2.9e-3 z^2 for f = 580 px, b = 7.5 cm
    assert step == pytest.approx(2.87e-3 * z * z, rel=0.05)
    assert KinectNoise().quantisation_step_coefficient == pytest.approx(2.87e-3, rel=0.01)


def test_quantised_depth_is_within_half_a_step():
    z = np.linspace(0.5, 3.0, 1000, dtype=np.float32)
    q = quantise_depth(z)
    assert np.all(np.abs(q - z) <= 0.5 * 2.9e-3 * z**2 + 1e-4)
    assert quantise_depth(np.zeros(3, np.float32)).tolist() == [0, 0, 0]  # no reading stays none


def _flat(z: float, cos: float = 1.0, shape=(120, 160)):  # noqa: ANN001, ANN202
    depth = np.full(shape, z, np.float32)
    rgb = np.full(shape + (3,), 128, np.uint8)
    return depth, rgb, np.full(shape, cos, np.float32)


def test_same_seed_same_frame_other_seed_other_frame():
    d, c, cos = _flat(1.0)
    a = apply_kinect_noise(d, c, cos, np.random.default_rng(5))
    b = apply_kinect_noise(d, c, cos, np.random.default_rng(5))
    other = apply_kinect_noise(d, c, cos, np.random.default_rng(6))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], other[0])


def test_axial_noise_matches_nguyen_at_one_metre():
    d, c, cos = _flat(1.0)
    z, _ = apply_kinect_noise(d, c, cos, np.random.default_rng(0))
    valid = z[z > 0]
    expected = axial_sigma(np.float32(1.0), np.float32(0.0))  # 0.0012 + 0.0019 * 0.36 m
    assert expected == pytest.approx(0.001884)
    # quantisation (step 2.9 mm, uniform: sd 0.83 mm) adds to the Gaussian's variance
    assert valid.std() == pytest.approx(np.sqrt(expected**2 + 2.87e-3**2 / 12), rel=0.15)
    assert abs(valid.mean() - 1.0) < 1e-3


def test_grazing_surfaces_and_far_side_of_edges_lose_depth():
    d, c, _ = _flat(1.0)
    grazing = np.full(d.shape, np.cos(np.deg2rad(85)), np.float32)
    z, _ = apply_kinect_noise(d, c, grazing, np.random.default_rng(0))
    assert (z > 0).mean() == 0.0
    half = np.full(d.shape, np.cos(np.deg2rad(75)), np.float32)  # half-way up the 70-80 degree ramp
    z, _ = apply_kinect_noise(d, c, half, np.random.default_rng(0))
    assert 0.35 < (z > 0).mean() < 0.65
    step = d.copy()
    step[:, 80:] = 1.3  # a 30 cm step: the far side's edge column loses depth half of the time
    z, _ = apply_kinect_noise(step, c, np.ones_like(d), np.random.default_rng(0))
    far_edge = (z[:, 79:83] == 0).mean()
    assert far_edge > 0.1
    assert (z[:, 5:60] == 0).mean() == 0.0  # away from edges nothing is lost


def test_near_limit_and_colour_blur():
    d, c, cos = _flat(0.4)
    z, _ = apply_kinect_noise(d, c, cos, np.random.default_rng(0))
    assert (z > 0).sum() == 0  # nearer than the Kinect's 0.5 m
    d, _, cos = _flat(1.0)
    checker = (np.indices(d.shape).sum(axis=0) % 2 * 255).astype(np.uint8)
    rgb = np.repeat(checker[..., None], 3, axis=2)
    _, blurred = apply_kinect_noise(d, rgb, cos, np.random.default_rng(0), KinectNoise(color_noise=0))
    assert blurred.std() < 0.5 * rgb.std()
