"""Normals against PCL 1.13's NormalEstimation, and the organised estimator on a real scene."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rigid import rotations, scales, translations
from scipy.spatial import cKDTree

from kinrec.features import estimate_normals, organized_normals, radius_pairs


def _angles_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # atan2(|a x b|, a.b): exact near 0, where arccos of a float32 dot product is off by ~0.02 deg
    a, b = a.astype(np.float64), b.astype(np.float64)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b)))


def test_normals_match_pcl_on_all_views(ref_views, ref_samples):
    fractions = []
    for view in ref_views + ref_samples:
        ours = estimate_normals(view.points, radius=0.015)
        ref = view.estimated_normals
        assert ours.shape == ref.shape and ours.dtype == np.float32
        nan_ref = ~np.isfinite(ref).all(axis=1)
        # same neighbourhoods as PCL's kd-tree: the same points get NaN (fewer than 3 neighbours)
        np.testing.assert_array_equal(~np.isfinite(ours).all(axis=1), nan_ref, err_msg=view.name)
        ang = _angles_deg(ours[~nan_ref], ref[~nan_ref])
        fractions.append(np.mean(ang <= 2.0))
        assert fractions[-1] >= 0.99, view.name
    assert np.mean(fractions) >= 0.999


def test_normals_face_the_viewpoint_and_are_unit(one_view):
    n = estimate_normals(one_view.points, radius=0.015)
    ok = np.isfinite(n).all(axis=1)
    np.testing.assert_allclose(np.linalg.norm(n[ok], axis=1), 1.0, atol=1e-5)
    assert np.all(np.einsum("ij,ij->i", -one_view.points[ok], n[ok]) >= 0)
    vp = np.array([0.0, 0.0, 5.0])  # behind the object: every normal flips
    n2 = estimate_normals(one_view.points, radius=0.015, viewpoint=vp)
    assert np.all(np.einsum("ij,ij->i", vp - one_view.points[ok], n2[ok]) >= 0)


def test_knn_normals_and_shared_tree(one_view):
    pts = one_view.points
    tree = cKDTree(pts)
    a = estimate_normals(pts, k=30, tree=tree)
    assert np.isfinite(a).all()
    _, idx = tree.query(pts[::50], k=30)
    for row, nb in zip(range(0, len(pts), 50), idx):
        _, vecs = np.linalg.eigh(np.cov(pts[nb].T.astype(np.float64), bias=True))
        assert abs(vecs[:, 0] @ a[row]) > np.cos(np.radians(0.1))
    np.testing.assert_array_equal(estimate_normals(pts, radius=0.015, tree=tree),
                                  estimate_normals(pts, radius=0.015))
    with pytest.raises(ValueError):
        estimate_normals(pts)
    with pytest.raises(ValueError):
        estimate_normals(pts, radius=0.01, k=10)


def test_isolated_points_get_nan():
    pts = np.array([[0, 0, 1], [0.001, 0, 1], [1, 1, 1], [0, 0.001, 1], [0.0005, 0.0005, 1.0005]],
                   dtype=np.float32)
    n = estimate_normals(pts, radius=0.01)
    assert np.isnan(n[2]).all() and np.isfinite(np.delete(n, 2, axis=0)).all()


def test_radius_pairs_are_strictly_inside():
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 0.05, (500, 3)).astype(np.float32)
    i, j, d2 = radius_pairs(pts, 0.01)
    assert np.all(i < j) and np.all(d2 < np.float32(1e-4))
    brute = np.sum((pts[:, None].astype(np.float64) - pts[None]) ** 2, axis=2) < 1e-4
    assert abs(len(i) - (np.triu(brute, 1).sum())) <= 2  # float32 vs float64 at the boundary


@settings(max_examples=10, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31))
def test_normals_invariant_to_point_order(one_view, seed):
    pts = one_view.points[:1500]
    perm = np.random.default_rng(seed).permutation(len(pts))
    a = estimate_normals(pts, radius=0.015)
    b = estimate_normals(pts[perm], radius=0.015)
    ok = np.isfinite(a).all(axis=1)
    assert np.array_equal(ok[perm], np.isfinite(b).all(axis=1))
    assert np.all(_angles_deg(a[perm][ok[perm]], b[ok[perm]]) < 1e-4)


def test_plane_normals_exact():
    u, v = np.meshgrid(np.linspace(-0.05, 0.05, 40), np.linspace(-0.05, 0.05, 40))
    normal = np.array([0.2, -0.3, -1.0]) / np.linalg.norm([0.2, -0.3, -1.0])
    a = np.cross(normal, [1.0, 0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    pts = (np.array([0, 0, 1.0]) + u.reshape(-1, 1) * a + v.reshape(-1, 1) * b).astype(np.float32)
    n = estimate_normals(pts, radius=0.01)
    assert np.all(_angles_deg(n, np.tile(normal, (len(n), 1))) < 0.05)


def test_organized_normals_on_a_real_scene(data_dir):
    from kinrec.io.pcd import read_pcd

    frame = read_pcd(data_dir / "mosd" / "learn" / "learn0.pcd")
    n = organized_normals(frame.points, frame.shape)
    assert n.shape == (len(frame.points), 3) and n.dtype == np.float32
    finite = np.isfinite(frame.points).all(axis=1)
    ok = np.isfinite(n).all(axis=1)
    assert not ok[~finite].any() and ok[finite].mean() > 0.95
    assert np.all(np.einsum("ij,ij->i", -frame.points[ok], n[ok]) >= 0)
    # agrees with the unorganised estimator on most points (table and object faces) of a crop
    grid = frame.points.reshape(*frame.shape, 3)[200:320, 240:400].reshape(-1, 3)
    crop_normals = n.reshape(*frame.shape, 3)[200:320, 240:400].reshape(-1, 3)
    fin = np.isfinite(grid).all(axis=1)
    ref = estimate_normals(grid[fin], radius=0.015)
    both = np.isfinite(crop_normals[fin]).all(axis=1) & np.isfinite(ref).all(axis=1)
    ang = _angles_deg(crop_normals[fin][both], ref[both])
    assert np.median(ang) < 5.0 and np.mean(ang < 15.0) > 0.85


@settings(max_examples=10, deadline=None, derandomize=True)
@given(rot=rotations, shift=translations)
def test_normals_turn_with_a_rigid_motion(one_view, rot, shift):
    # Cloud and sensor moved together: each normal is the old one turned by the same rotation.
    pts = one_view.points[:1500]
    a = estimate_normals(pts, radius=0.015)
    moved_pts = (pts.astype(np.float64) @ rot.T + shift).astype(np.float32)
    b = estimate_normals(moved_pts, radius=0.015, viewpoint=shift)
    ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    assert ok.mean() > 0.99
    # float32 coordinates re-rounded: a neighbour on the radius may come or go for the odd point
    assert np.mean(_angles_deg((a[ok] @ rot.T).astype(np.float32), b[ok]) < 0.5) > 0.99


@settings(max_examples=10, deadline=None, derandomize=True)
@given(scale=scales)
def test_normals_invariant_to_scale_with_the_radius(one_view, scale):
    pts = one_view.points[:1500]
    a = estimate_normals(pts, radius=0.015)
    b = estimate_normals((pts.astype(np.float64) * scale).astype(np.float32), radius=0.015 * scale)
    ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    assert ok.mean() > 0.99
    assert np.mean(_angles_deg(a[ok], b[ok]) < 0.5) > 0.99
