"""Describing one object: every descriptor the database stores, with the right shapes."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.db.views import DESCRIPTOR_SIZES
from kinrec.frame import Frame
from kinrec.recognize.description import describe_view, voxel_grid


def _box_points(rng: np.random.Generator, n: int = 3000) -> np.ndarray:
    """Points on three visible faces of a 10 x 6 x 15 cm box about 0.9 m in front of the camera."""
    faces = []
    for _ in range(n // 3):
        u, v = rng.random(2)
        faces.append([u * 0.10, v * 0.15, 0.0])        # front face
        faces.append([0.0, v * 0.15, u * 0.06])        # side face
        faces.append([u * 0.10, 0.0, v * 0.06])        # top face
    return (np.array(faces) + [-0.05, -0.05, 0.9]).astype(np.float32)


def test_voxel_grid_means_points_and_extras() -> None:
    pts = np.array([[0.001, 0.001, 0.001], [0.003, 0.003, 0.003], [0.011, 0.0, 0.0]], np.float32)
    cols = np.array([[10, 20, 30], [30, 40, 50], [0, 0, 0]], np.float64)
    out, mean_cols = voxel_grid(pts, 0.005, cols)
    assert out.shape == (2, 3)
    row = int(np.argmin(out[:, 0]))
    np.testing.assert_allclose(out[row], [0.002, 0.002, 0.002], atol=1e-7)
    np.testing.assert_allclose(mean_cols[row], [20, 30, 40])


def test_describe_view_fills_every_descriptor() -> None:
    rng = np.random.default_rng(0)
    pts = _box_points(rng)
    colors = np.tile(np.array([[200, 30, 30]], np.uint8), (len(pts), 1))
    rec = describe_view(Frame(points=pts, colors=colors), name="red_box", category="box", color="red")
    for key, size in DESCRIPTOR_SIZES.items():
        assert rec.descriptors[key].shape == (size,), key
        assert np.isfinite(rec.descriptors[key]).all()
    # VFH blocks are normalised to 100 (f1, f2, f3, viewpoint).
    for lo, hi in ((0, 45), (45, 90), (90, 135), (180, 308)):
        assert abs(rec.descriptors["vfh"][lo:hi].sum() - 100) < 0.5
    # A red object's hue histogram sits at hue ~0 (first or last bins).
    hue = rec.descriptors["fpfh_hue"][135:]
    assert hue[:3].sum() + hue[-3:].sum() > 0.9 * hue.sum()
    assert rec.size[2] > 0.1 and rec.cloud.shape[1] == 3 and len(rec.cloud) < len(pts)


@settings(max_examples=10, deadline=None)
@given(st.floats(-0.3, 0.3), st.floats(-0.2, 0.2))
def test_size_is_translation_invariant(dx: float, dy: float) -> None:
    rng = np.random.default_rng(1)
    pts = _box_points(rng, 900)
    a = describe_view(Frame(points=pts), name="b").size
    b = describe_view(Frame(points=pts + np.float32([dx, dy, 0])), name="b").size
    np.testing.assert_allclose(a, b, atol=0.006)


def test_a_query_computes_only_the_keys_asked_for_and_what_they_need() -> None:
    from kinrec.recognize.description import describe_points, descriptor_keys

    pts = _box_points(np.random.default_rng(3))
    cols = np.full((len(pts), 3), (200, 40, 40), np.uint8)
    everything = describe_points(pts, cols)
    assert set(everything.descriptors) == set(descriptor_keys())
    only = describe_points(pts, cols, keys=("fpfh_hue",))
    assert set(only.descriptors) == {"fpfh_hue", "vfh"}  # fpfh_hue reads the VFH's shape bins
    np.testing.assert_array_equal(only.descriptors["fpfh_hue"], everything.descriptors["fpfh_hue"])
    assert describe_points(pts, cols, keys=()).descriptors == {}


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 300), st.integers(1, 4), st.sampled_from([np.float32, np.float64, np.int64]),
       st.integers(0, 2**32 - 1))
def test_column_extremes_are_numpys_axis_reductions(n, c, dtype, seed):
    """The per-column min / max describing uses (faster than a strided reduction) are the same values."""
    from kinrec.recognize.description import _column_max, _column_min

    a = (np.random.default_rng(seed).normal(size=(n, c)) * 1000).astype(dtype)
    for mine, numpy in ((_column_min(a), a.min(axis=0)), (_column_max(a), a.max(axis=0))):
        assert mine.dtype == numpy.dtype and np.array_equal(mine, numpy)
