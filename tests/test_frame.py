"""The shared camera type: projection and back-projection are each other's inverse."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.frame import Intrinsics

cameras = st.builds(Intrinsics,
                    fx=st.floats(100, 1500), fy=st.floats(100, 1500),
                    cx=st.floats(-50, 700), cy=st.floats(-50, 500),
                    width=st.integers(1, 40), height=st.integers(1, 30))


@settings(max_examples=60, deadline=None)
@given(k=cameras, seed=st.integers(0, 2**32 - 1),
       origin=st.tuples(st.integers(0, 600), st.integers(0, 400)),
       dtype=st.sampled_from([np.float32, np.float64]))
def test_backproject_then_project_gives_the_pixel_grid(k, seed, origin, dtype):
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.3, 6.0, (k.height, k.width))
    depth[rng.random(depth.shape) < 0.2] = 0.0  # no reading
    points = k.backproject(depth, origin=origin, dtype=dtype)
    assert points.shape == (k.height * k.width, 3) and points.dtype == np.float32
    seen = depth.reshape(-1) > 0
    assert np.isnan(points[~seen]).all(axis=1).all()
    np.testing.assert_allclose(points[seen, 2], depth.reshape(-1)[seen], rtol=1e-6)
    v, u = np.divmod(np.arange(depth.size), k.width)
    grid = np.stack([u + origin[0], v + origin[1]], axis=1)
    np.testing.assert_allclose(k.project(points[seen]), grid[seen], atol=2e-3)


@settings(max_examples=60, deadline=None)
@given(k=cameras, seed=st.integers(0, 2**32 - 1))
def test_project_then_backproject_gives_the_points(k, seed):
    rng = np.random.default_rng(seed)
    points = np.column_stack([rng.uniform(-2, 2, 50), rng.uniform(-2, 2, 50), rng.uniform(0.2, 8, 50)])
    back = k.backproject(points[:, 2], k.project(points), dtype=np.float64)
    np.testing.assert_allclose(back, points, rtol=1e-5, atol=1e-6)


def test_backproject_follows_the_pinhole_formula_in_float32():
    k = Intrinsics(500.0, 400.0, 2.0, 1.0, 4, 3)
    depth = np.array([[1.0, 2.0, 0.0, 1.0], [np.nan, 1.0, 1.0, 1.0], [3.0, 1.0, 1.0, -1.0]])
    points = k.backproject(depth)
    f32 = np.float32
    assert points[1 * 4 + 3].tolist() == [(f32(3) - f32(2)) / f32(500) * f32(1),
                                          (f32(1) - f32(1)) / f32(400) * f32(1), 1.0]
    assert points[2 * 4 + 0, 0] == (f32(0) - f32(2)) / f32(500) * f32(3)
    assert np.isnan(points[[2, 4, 11]]).all()  # 0, NaN and negative depth: no reading


def test_backproject_checks_pixel_count():
    with pytest.raises(ValueError, match="3 pixels for 2 depth values"):
        Intrinsics().backproject(np.ones(2), np.zeros((3, 2)))


def test_project_behind_the_camera_is_not_finite_without_warning():
    with np.errstate(all="raise"):
        uv = Intrinsics().project(np.array([[0.1, 0.2, 0.0], [0.0, 0.0, 0.0]]))
    assert not np.isfinite(uv).any()
