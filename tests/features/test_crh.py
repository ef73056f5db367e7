"""CRH against PCL 1.13, its circular shift under camera roll, and roll recovery."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rigid import scales

from kinrec.features import (
    camera_axis_rotation,
    centroid_f32,
    crh,
    crh_roll_candidates,
    roll_correlation,
    roll_transform,
)


def _roll_about_line_of_sight(points, normals, degrees):
    """Rotate a view by ``degrees`` about the camera ray through its centroid (right-handed)."""
    c = centroid_f32(points).astype(np.float64)
    axis = c / np.linalg.norm(c)
    t = np.radians(degrees)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + np.sin(t) * k + (1 - np.cos(t)) * (k @ k)
    return (points @ rot.T).astype(np.float32), (normals @ rot.T).astype(np.float32)


def _roll_histogram(points, normals):
    """The 90-bin weighted roll histogram that CRH transforms (recomputed independently)."""
    n = normals.astype(np.float64) @ camera_axis_rotation(centroid_f32(points)).T
    ang = (np.degrees(np.arctan2(n[:, 1], n[:, 0])) + 180.0) % 360.0
    return np.bincount((ang // 4).astype(int) % 90, weights=np.hypot(n[:, 0], n[:, 1]), minlength=90)


@pytest.mark.parametrize("key", ["file_normals", "estimated_normals"])
def test_crh_matches_pcl_on_all_views(ref_views, ref_samples, key):
    worst = 0.0
    for view in ref_views + ref_samples:
        if view.record[key] is None:
            continue
        pts, nrm = view.normal_set(key)
        ours = crh(pts, nrm)
        assert ours.shape == (90,) and ours.dtype == np.float32
        worst = max(worst, float(np.abs(ours - np.asarray(view.record[key]["crh"])).max()))
    assert worst < 1e-5


def test_crh_layout(one_view):
    pts, nrm = one_view.normal_set("file_normals")
    h = crh(pts, nrm)
    assert h[0] == 1.0
    spec = np.fft.rfft(_roll_histogram(pts, nrm))
    spec /= spec[0].real
    np.testing.assert_allclose(h[1:89:2], spec[1:45].real, atol=1e-5)
    np.testing.assert_allclose(h[2:89:2], spec[1:45].imag, atol=1e-5)
    assert h[89] == pytest.approx(spec[45].real, abs=1e-5)


@settings(max_examples=12, deadline=None, derandomize=True)
@given(steps=st.integers(0, 89))
def test_roll_histogram_shifts_circularly_under_roll(one_view, steps):
    pts, nrm = one_view.normal_set("file_normals")
    # a roll by a whole number of 4-degree bins shifts the histogram by as many bins
    rolled = _roll_about_line_of_sight(pts, nrm, 4.0 * steps)
    a = _roll_histogram(pts, nrm)
    b = _roll_histogram(*rolled)
    moved = np.abs(np.roll(a, steps) - b).sum() / a.sum()
    assert moved < 0.08  # only votes within float noise of a bin edge move
    # ... which is a phase ramp of the CRH spectrum: |F_k| is invariant
    ha, hb = crh(pts, nrm), crh(*rolled)
    mag = lambda h: np.hypot(h[1:89:2], h[2:89:2])  # noqa: E731
    np.testing.assert_allclose(mag(hb), mag(ha), atol=0.03)


@pytest.mark.parametrize("degrees", [0.0, 13.0, 90.0, 181.0, 297.0])
def test_roll_is_recovered_and_transform_maps_the_view(ref_views, degrees):
    for view in ref_views[::30]:
        pts, nrm = view.normal_set("file_normals")
        r_pts, r_nrm = _roll_about_line_of_sight(pts, nrm, degrees)
        cands = crh_roll_candidates(crh(r_pts, r_nrm), crh(pts, nrm))
        assert 1 <= len(cands) <= 5
        best = np.degrees(cands[0][0])
        err = (best - degrees + 180.0) % 360.0 - 180.0
        assert abs(err) <= 4.0, (view.name, best)
        t = roll_transform(centroid_f32(pts), centroid_f32(r_pts), cands[0][0])
        moved = pts @ t[:3, :3].T + t[:3, 3]
        extent = np.linalg.norm(pts - pts.mean(axis=0), axis=1).max()
        # a 4-degree error moves the farthest point by extent * 4 deg at most
        assert np.abs(moved - r_pts).max() <= extent * np.radians(4.5) + 1e-4


def test_roll_transform_is_rigid_and_exact_for_the_same_view(one_view):
    pts, _ = one_view.normal_set("file_normals")
    c = centroid_f32(pts)
    t = roll_transform(c, c, 0.0)
    np.testing.assert_allclose(t, np.eye(4), atol=1e-12)
    t = roll_transform(c, c + np.array([0.1, 0.0, 0.2]), 1.0)
    np.testing.assert_allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(t[:3, :3]) == pytest.approx(1.0)
    np.testing.assert_allclose(t[:3, :3] @ c + t[:3, 3], c + np.array([0.1, 0.0, 0.2]), atol=1e-12)


def test_candidates_rule(one_view):
    pts, nrm = one_view.normal_set("file_normals")
    h = crh(pts, nrm)
    corr = roll_correlation(h, h)
    assert corr.shape == (180,) and np.argmax(corr) == 0 and corr[0] == pytest.approx(1.0)
    cands = crh_roll_candidates(h, h, threshold=0.0, max_candidates=5)
    assert len(cands) == 5
    values = [v for _, v in cands]
    assert values == sorted(values, reverse=True)
    bins = [round(a / (2 * np.pi / 180)) for a, _ in cands]
    for i in range(len(bins)):
        for j in range(i):
            d = abs(bins[i] - bins[j])
            assert min(d, 180 - d) >= 5
    assert crh_roll_candidates(h, h, threshold=1.0) == cands[:1]


@settings(max_examples=10, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31))
def test_crh_invariant_to_point_order(one_view, seed):
    pts, nrm = one_view.normal_set("file_normals")
    perm = np.random.default_rng(seed).permutation(len(pts))
    np.testing.assert_allclose(crh(pts[perm], nrm[perm]), crh(pts, nrm), atol=1e-5)


def test_crh_degenerate_input():
    pts = np.array([[0, 0, 1.0], [0, 0, 1.01]], np.float32)  # centroid on the optical axis
    along_sight = np.array([[0, 0, -1.0], [0, 0, -1.0]], np.float32)
    h = crh(pts, along_sight)
    assert h[0] == 1.0 and not h[1:].any()
    assert crh(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32))[0] == 1.0
    with pytest.raises(ValueError):
        crh(pts, along_sight[:1])
    with pytest.raises(ValueError):
        crh(pts, np.zeros((2, 4), np.float32))


@settings(max_examples=10, deadline=None, derandomize=True)
@given(scale=scales)
def test_crh_invariant_to_scale_about_the_camera(one_view, scale):
    # CRH reads the normals in the frame of the line of sight through the centroid: scaling the view
    # about the camera keeps both.
    pts, nrm = one_view.normal_set("file_normals")
    a = crh(pts, nrm)
    b = crh((pts.astype(np.float64) * scale).astype(np.float32), nrm)
    np.testing.assert_allclose(a, b, atol=2e-3)
