"""H-S histograms via OpenCV."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.features import compare_hs, hs_histogram


@pytest.fixture(scope="module")
def milk_colors(exactness_dirs):
    from kinrec.io.pcd import read_pcd

    return read_pcd(exactness_dirs[0] / "pcl_samples" / "milk_color.pcd", drop_nan=True).colors


def test_hs_histogram_shape_and_normalisation(milk_colors):
    h = hs_histogram(milk_colors)
    assert h.shape == (30, 32) and h.dtype == np.float32
    assert h.sum() == pytest.approx(1.0, abs=1e-5)
    assert h.ravel().size == 960  # kinrec.db key "hs_hist"
    assert not hs_histogram(np.zeros((0, 3), np.uint8)).any()


def test_hs_histogram_bins():
    # pure red: OpenCV hue 0, saturation 255 -> bin (0, 31); pure green: hue 60 -> bin (10, 31)
    h = hs_histogram(np.array([[255, 0, 0], [0, 255, 0], [0, 255, 0]], np.uint8))
    assert h[0, 31] == pytest.approx(1 / 3) and h[10, 31] == pytest.approx(2 / 3)
    dark = hs_histogram(np.array([[255, 0, 0], [5, 0, 0]], np.uint8), value_threshold=20)
    assert dark[0, 31] == pytest.approx(1.0)


def test_compare_hs(milk_colors):
    h = hs_histogram(milk_colors)
    assert compare_hs(h, h) == pytest.approx(1.0)
    assert compare_hs(h, h, "bhattacharyya") == pytest.approx(0.0, abs=1e-6)
    assert compare_hs(h, h, "chisqr") == pytest.approx(0.0)
    assert compare_hs(h.ravel(), h, "intersection") == pytest.approx(1.0, abs=1e-5)
    red = hs_histogram(np.tile(np.array([[250, 10, 10]], np.uint8), (50, 1)))
    assert compare_hs(h, red, "bhattacharyya") > compare_hs(h, h, "bhattacharyya")
    assert compare_hs(h, red) < 1.0
    perm = np.random.default_rng(0).permutation(len(milk_colors))
    assert compare_hs(h, hs_histogram(milk_colors[perm])) == pytest.approx(1.0)
    with pytest.raises(ValueError):
        compare_hs(h, h, "emd")
    with pytest.raises(ValueError):
        compare_hs(h, h.ravel()[:100])


def test_interior_mask_drops_the_border_ring():
    from kinrec.features import interior_mask

    mask = np.zeros((20, 30), bool)
    mask[5:15, 5:25] = True  # a 10 x 20 block
    inner = interior_mask(mask, 2)
    assert (inner <= mask).all()  # a subset
    assert inner[7:13, 7:23].all() and inner.sum() == 6 * 16  # 2 px off every side (square corners)
    assert not inner[5:7].any() and not inner[:, 23:].any()
    assert np.array_equal(interior_mask(mask, 0), mask)
    # a 3-px line would vanish at 2 px: it keeps its pixels rather than lose every colour
    line = np.zeros((20, 30), bool)
    line[9:12, 2:28] = True
    assert np.array_equal(interior_mask(line, 2), line)
    assert interior_mask(line, 1).sum() == 24  # 1 px: the middle row, less its two ends
    # the mask touching the image edge is eroded there too (pixels outside count as background)
    edge = np.ones((10, 10), bool)
    assert interior_mask(edge, 1).sum() == 64


def test_half_plane_cuts_are_seeded_and_keep_their_share():
    from kinrec.features._color import half_plane_cuts

    u, v = np.meshgrid(np.arange(40.0), np.arange(30.0))
    uv = np.c_[u.ravel(), v.ravel()]
    cuts = half_plane_cuts(uv, 6, (0.5, 0.9), seed=3)
    assert cuts.shape == (6, len(uv)) and cuts.dtype == bool
    assert np.array_equal(cuts, half_plane_cuts(uv, 6, (0.5, 0.9), seed=3))  # same seed, same cuts
    assert not np.array_equal(cuts, half_plane_cuts(uv, 6, (0.5, 0.9), seed=4))
    share = cuts.mean(axis=1)
    assert np.all((share >= 0.5) & (share <= 0.9 + 1 / len(uv)))
    # each copy is one side of a straight line: the kept and the dropped points' convex hulls are
    # disjoint (scattered points: no two on one line by chance)
    from scipy.spatial import Delaunay

    scattered = np.random.default_rng(0).uniform(0, 40, (500, 2))
    for keep in half_plane_cuts(scattered, 6, (0.5, 0.9), seed=3):
        assert (Delaunay(scattered[keep]).find_simplex(scattered[~keep]) < 0).all()
        assert (Delaunay(scattered[~keep]).find_simplex(scattered[keep]) < 0).all()
    exact = half_plane_cuts(uv, 3, (0.5, 0.5), seed=0)
    assert np.all(exact.sum(axis=1) == len(uv) // 2)
    assert np.all(half_plane_cuts(uv, 2, (1.0, 1.0)))
    assert half_plane_cuts(np.zeros((0, 2)), 2).shape == (2, 0)
    with pytest.raises(ValueError, match="keep"):
        half_plane_cuts(uv, 2, (0.0, 0.5))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 200), low=st.floats(0.05, 1.0))
def test_half_plane_cuts_keep_at_least_one_point_and_at_most_the_high_share(seed, n, low):
    from kinrec.features._color import half_plane_cuts

    uv = np.random.default_rng(seed).normal(size=(n, 2))
    cuts = half_plane_cuts(uv, 3, (low, 1.0), seed=seed)
    assert np.all(cuts.sum(axis=1) >= max(1, int(np.ceil(low * n - 1e-9))))
