"""FPFH against PCL 1.13's FPFHEstimation (mean over the view) and its invariances."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rigid import moved, rotations, translations
from scipy.spatial import cKDTree

from kinrec.features import fpfh, fpfh_mean, spfh


def test_fpfh_mean_matches_pcl(ref_views, ref_samples):
    worst = 0.0
    # every 20th view and the bunny keep the test fast; the benchmark checks all 134
    for view in ref_views[::20] + [v for v in ref_samples if v.name == "bun0.pcd"]:
        for key in ("file_normals", "estimated_normals"):
            if view.record[key] is None:
                continue
            pts, nrm = view.normal_set(key)
            ref = np.asarray(view.record[key]["fpfh_mean"])
            worst = max(worst, float(np.abs(fpfh_mean(pts, nrm, radius=0.03) - ref).max()))
    assert worst < 1e-4


def test_fpfh_blocks_sum_to_100(one_view):
    pts, nrm = one_view.normal_set("file_normals")
    h = fpfh(pts, nrm, tree=cKDTree(pts))
    assert h.shape == (len(pts), 33) and h.dtype == np.float32
    sums = h.reshape(-1, 3, 11).sum(axis=2)
    np.testing.assert_allclose(sums, 100.0, atol=1e-3)


def _brute_spfh(pts, nrm, radius):
    """Direct per-point SPFH loop (PCL's computePointSPFHSignature) for a handful of points."""
    from kinrec.features._pair import pair_features

    out = []
    d2 = ((pts[:, None].astype(np.float64) - pts[None]) ** 2).sum(axis=2)
    for p in range(len(pts)):
        nb = np.flatnonzero(d2[p] < radius * radius)
        others = nb[nb != p]
        hist = np.zeros(33)
        f1, f2, f3, _, ok = pair_features(np.repeat(pts[p:p + 1], len(others), 0),
                                          np.repeat(nrm[p:p + 1], len(others), 0), pts[others], nrm[others])
        b1 = np.clip(np.floor(11 * (f1[ok] + np.pi) / (2 * np.pi)), 0, 10).astype(int)
        b2 = np.clip(np.floor(11 * (f2[ok] + 1) / 2), 0, 10).astype(int)
        b3 = np.clip(np.floor(11 * (f3[ok] + 1) / 2), 0, 10).astype(int)
        for b, off in ((b1, 0), (b2, 11), (b3, 22)):
            np.add.at(hist, b + off, 100.0 / (len(nb) - 1))
        out.append(hist)
    return np.array(out)


def test_spfh_and_fpfh_follow_the_definition():
    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 0.04, (120, 3)).astype(np.float32)
    nrm = rng.normal(size=(120, 3))
    nrm = (nrm / np.linalg.norm(nrm, axis=1, keepdims=True)).astype(np.float32)
    s = spfh(pts, nrm, radius=0.02)
    np.testing.assert_allclose(s, _brute_spfh(pts, nrm, 0.02), atol=1e-3)
    # FPFH(p) = sum over neighbours q != p of SPFH(q) / d^2, blocks scaled to 100
    h = fpfh(pts, nrm, radius=0.02)
    d2 = ((pts[:, None].astype(np.float64) - pts[None]) ** 2).sum(axis=2)
    w = np.where((d2 < 0.02 ** 2) & (d2 > 0), 1.0 / np.where(d2 > 0, d2, 1), 0.0)
    raw = (w @ s.astype(np.float64)).reshape(-1, 3, 11)
    sums = raw.sum(axis=2, keepdims=True)
    expect = np.where(sums > 0, raw * 100 / np.where(sums > 0, sums, 1), 0).reshape(-1, 33)
    np.testing.assert_allclose(h, expect, rtol=1e-4, atol=1e-3)


def test_isolated_point_has_zero_fpfh():
    pts = np.array([[0, 0, 1], [0.01, 0, 1], [0, 0.01, 1], [1, 1, 1]], dtype=np.float32)
    nrm = np.tile(np.array([0, 0, -1], np.float32), (4, 1))
    h = fpfh(pts, nrm, radius=0.03)
    assert not h[3].any() and np.isfinite(h).all()


@settings(max_examples=8, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31), shift=st.tuples(*[st.floats(-0.3, 0.3)] * 3))
def test_fpfh_invariant_to_order_and_translation(one_view, seed, shift):
    pts, nrm = one_view.normal_set("file_normals")
    idx = np.random.default_rng(seed).choice(len(pts), 800, replace=False)
    pts, nrm = pts[idx], nrm[idx]
    perm = np.random.default_rng(seed + 1).permutation(len(pts))
    a = fpfh(pts, nrm)
    b = fpfh(pts[perm] + np.asarray(shift, np.float32), nrm[perm])
    # translation re-rounds coordinates: the odd pair moves bin (one of ~100 pairs: up to ~1 unit)
    diff = np.abs(a[perm] - b)
    assert np.median(diff) < 1e-4 and np.mean(diff > 0.5) < 0.01
    np.testing.assert_allclose(fpfh_mean(pts, nrm), fpfh_mean(pts[perm], nrm[perm]), atol=1e-4)


def test_fpfh_rejects_mismatched_normals(one_view):
    pts, nrm = one_view.normal_set("file_normals")
    with pytest.raises(ValueError):
        fpfh(pts, nrm[:-1])


@settings(max_examples=8, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31), rot=rotations, shift=translations)
def test_fpfh_invariant_to_a_rigid_motion(one_view, seed, rot, shift):
    # FPFH sees only the Darboux angles between point pairs: a rigid motion of points and normals
    # leaves it alone, up to the odd pair whose angle re-rounds across a bin edge.
    pts, nrm = one_view.normal_set("file_normals")
    idx = np.random.default_rng(seed).choice(len(pts), 800, replace=False)
    pts, nrm = pts[idx], nrm[idx]
    a = fpfh(pts, nrm)
    b = fpfh(*moved(pts, nrm, rot, shift))
    diff = np.abs(a - b)
    assert np.median(diff) < 1e-4 and np.mean(diff > 0.5) < 0.01
