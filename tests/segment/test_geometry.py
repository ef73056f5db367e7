"""Shared segmentation geometry: plane orientation and fits, hulls, prisms, clusters, oriented sizes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.segment.geometry import (
    convex_hull_on_plane,
    dot3,
    euclidean_clusters,
    fit_plane,
    groups_by_label,
    in_prism,
    orient_plane,
    oriented_size,
    points_in_hull_2d,
    ransac_plane,
)
from kinrec.segment.types import TablePlane

TABLE = np.array([0.0, -0.8, -0.6, 0.6])  # unit normal, the camera 0.6 m above it


def _table_points(n=2000, seed=0):
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(-0.4, 0.4, n), rng.uniform(-0.4, 0.4, n)
    e1, e2 = np.array([1.0, 0, 0]), np.cross(TABLE[:3], [1.0, 0, 0])
    return -TABLE[3] * TABLE[:3] + np.outer(a, e1) + np.outer(b, e2)


def test_orient_plane_puts_the_camera_above():
    np.testing.assert_allclose(orient_plane(-2 * TABLE), TABLE)
    np.testing.assert_allclose(orient_plane(TABLE), TABLE)


def test_fit_and_ransac_recover_a_plane_with_clutter():
    pts = _table_points()
    clutter = np.random.default_rng(1).uniform([-0.3, -0.3, 0.5], [0.3, 0.1, 1.0], (500, 3))
    np.testing.assert_allclose(fit_plane(pts), TABLE, atol=1e-9)
    plane, inliers = ransac_plane(np.vstack([pts, clutter]), 0.01, 200, seed=5)
    np.testing.assert_allclose(plane, TABLE, atol=2e-4)  # clutter within 1 cm joins the refit
    assert inliers[:2000].all() and inliers[2000:].mean() < 0.1


def test_hull_and_prism():
    pts = _table_points()
    hull = convex_hull_on_plane(pts, TABLE)
    assert len(hull) >= 4
    np.testing.assert_allclose(dot3(hull.astype(np.float64), TABLE[:3]) + TABLE[3], 0, atol=1e-6)
    table = TablePlane(TABLE, hull, len(pts))
    centre = -TABLE[3] * TABLE[:3]
    above = centre + np.outer([0.005, 0.05, 0.4, 0.6], TABLE[:3])
    assert in_prism(above, table, 0.01, 0.5).tolist() == [False, True, True, False]
    beside = centre + np.array([2.0, 0, 0]) + 0.05 * TABLE[:3]
    assert not in_prism(beside[None], table, 0.01, 0.5)[0]


def test_points_in_hull_2d_square():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])
    q = np.array([[0.5, 0.5], [1.5, 0.5], [0.0, 0.5], [-0.1, -0.1]])
    assert points_in_hull_2d(q, square).tolist() == [True, False, True, False]


@settings(max_examples=25, deadline=None)
@given(shift=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5)), seed=st.integers(0, 1000))
def test_clusters_invariant_to_translation_and_order(shift, seed):
    rng = np.random.default_rng(seed)
    blobs = [rng.normal(c, 0.003, (30, 3)) for c in ([0, 0, 0], [0.1, 0, 0], [0, 0.1, 0.05])]
    pts = np.vstack(blobs)
    base = euclidean_clusters(pts, 0.02)
    assert sorted(len(c) for c in base) == [30, 30, 30]
    moved = euclidean_clusters(pts + np.asarray(shift), 0.02)
    assert [c.tolist() for c in moved] == [c.tolist() for c in base]
    perm = rng.permutation(len(pts))
    shuffled = euclidean_clusters(pts[perm], 0.02)
    assert sorted(sorted(perm[c].tolist()) for c in shuffled) == sorted(sorted(c.tolist()) for c in base)


def test_cluster_size_limits_and_groups():
    assert groups_by_label(np.array([1, 1, 0, -1, 2, 2, 2]), min_size=2)[0].tolist() == [4, 5, 6]
    assert [g.tolist() for g in groups_by_label(np.array([1, 1, 0, -1, 2, 2, 2]), 1, 2)] == [[0, 1], [2]]


@pytest.mark.parametrize("angle", [0.0, 0.4, 1.2])
def test_oriented_size_of_a_rotated_box(angle):
    rng = np.random.default_rng(2)
    w, d, h = 0.2, 0.08, 0.15
    local = rng.uniform([-w / 2, -d / 2, 0], [w / 2, d / 2, h], (3000, 3))
    local[:8] = [[sx * w / 2, sy * d / 2, sz * h] for sx in (-1, 1) for sy in (-1, 1) for sz in (0, 1)]
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    e1, e2 = np.array([1.0, 0, 0]), np.cross(TABLE[:3], [1.0, 0, 0])
    basis = np.stack([e1, e2, TABLE[:3]])  # table coordinates -> camera
    pts = -TABLE[3] * TABLE[:3] + (local @ rot.T) @ basis + np.array([0.05, 0, 0])
    np.testing.assert_allclose(oriented_size(pts, TABLE), [w, d, h], atol=1e-5)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(64, 3000), stretch=st.floats(0.01, 100))
def test_hull_candidates_keep_every_hull_vertex(seed, n, stretch):
    from scipy.spatial import ConvexHull

    from kinrec.segment.geometry import hull_candidates

    rng = np.random.default_rng(seed)
    uv = rng.normal(size=(n, 2)) * [stretch, 1.0] @ np.array([[0.8, 0.6], [-0.6, 0.8]])
    kept = {tuple(p) for p in hull_candidates(uv)}
    assert {tuple(p) for p in uv[ConvexHull(uv).vertices]} <= kept


def _brute_clusters(p: np.ndarray, r: float) -> list[list[int]]:
    from scipy.sparse.csgraph import connected_components

    d = np.sqrt(((p[:, None, :] - p[None, :, :]) ** 2).sum(-1))
    _, lab = connected_components(d <= r, directed=False)
    return sorted(sorted(np.flatnonzero(lab == k).tolist()) for k in np.unique(lab))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 300), dims=st.sampled_from([2, 3]),
       tol=st.sampled_from([0.01, 0.03, 0.1, 0.4]), dense=st.booleans())
def test_euclidean_clusters_exact_sparse_and_dense(seed, n, dims, tol, dense):
    rng = np.random.default_rng(seed)
    if dense:  # many neighbours within the tolerance: the sub-cluster path
        centres = rng.random((4, dims)) * 0.5
        pts = np.vstack([rng.normal(c, 0.01, (max(1, n // 4), dims)) for c in centres])
    else:
        pts = rng.random((n, dims))
    got = sorted(sorted(c.tolist()) for c in euclidean_clusters(pts, tol))
    assert got == _brute_clusters(pts, tol)


# The fast paths below must give the same floats / booleans as their plain definitions (issue 10: the
# segmentation was made faster without moving a single label).


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 20_000), scale=st.sampled_from([1e-3, 1.0, 1e3]))
def test_mean_rows_is_numpy_mean_over_rows(seed, n, scale):
    from kinrec.segment.geometry import _mean_rows

    rng = np.random.default_rng(seed)
    pts = (rng.normal(size=(n, 3)) * scale + rng.normal(size=3)).astype(np.float32)
    assert np.array_equal(_mean_rows(pts), pts.astype(np.float64).mean(axis=0))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 5000), sides=st.integers(3, 40),
       margin=st.sampled_from([0.0, 0.05]))
def test_points_in_hull_2d_box_shortcut_matches_every_facet(seed, n, sides, margin):
    from kinrec.segment.geometry import hull_equations

    rng = np.random.default_rng(seed)
    poly = rng.normal(size=(sides, 2)) * [1.0, rng.uniform(0.1, 3.0)]
    uv = rng.uniform(-2.5, 2.5, size=(n, 2))
    eq = hull_equations(poly)
    if eq is None:
        return
    eq = eq - np.array([0.0, 0.0, margin])
    plain = np.ones(n, dtype=bool)
    for a, b, c in eq:
        plain &= uv[:, 0] * a + uv[:, 1] * b <= 1e-9 - c
    assert np.array_equal(points_in_hull_2d(uv, poly, eq), plain)
    assert np.array_equal(points_in_hull_2d((uv[:, 0].copy(), uv[:, 1].copy()), poly, eq), plain)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(64, 4000))
def test_plane_uv_and_dot3_are_the_plain_formulas(seed, n):
    from kinrec.segment.geometry import plane_basis, plane_coordinates

    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(n, 3)).astype(np.float32)
    p64 = pts.astype(np.float64)
    basis = plane_basis(TABLE[:3])
    plain = np.stack([p64[:, 0] * basis[k, 0] + p64[:, 1] * basis[k, 1] + p64[:, 2] * basis[k, 2]
                      for k in range(2)], axis=1)
    assert np.array_equal(plane_coordinates(pts, TABLE), plain)
    v = TABLE[:3].astype(np.float32)
    assert np.array_equal(dot3(pts, TABLE[:3]), pts[:, 0] * v[0] + pts[:, 1] * v[1] + pts[:, 2] * v[2])


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n_groups=st.integers(1, 8), organised=st.booleans())
def test_make_objects_is_each_object_on_its_own(seed, n_groups, organised):
    """The objects' points, colours, sizes and centroids, gathered and measured for all objects at
    once, are those of each object gathered and measured alone (``oriented_size``, ``_mean_rows``),
    on two tables and without one."""
    from kinrec.frame import Frame
    from kinrec.segment.geometry import _mean_rows, make_objects
    from kinrec.segment.types import TablePlane

    rng = np.random.default_rng(seed)
    h, w = 30, 40
    pts = np.column_stack([rng.uniform(-0.3, 0.3, h * w), rng.uniform(-0.2, 0.2, h * w),
                           rng.uniform(0.6, 1.0, h * w)]).astype(np.float32)
    colors = rng.integers(0, 256, size=(h * w, 3), dtype=np.uint8)
    frame = Frame(points=pts, colors=colors, shape=(h, w) if organised else None)
    tilt = np.array([0.0, -0.8, -0.6])
    tables = [TablePlane(coefficients=np.append(tilt, 0.9), hull=np.zeros((0, 3), np.float32), n_inliers=0),
              TablePlane(coefficients=np.append(tilt / np.linalg.norm(tilt + [0.1, 0, 0]) + [0.1, 0, 0], 0.7),
                         hull=np.zeros((0, 3), np.float32), n_inliers=0)]
    groups = [np.sort(rng.choice(h * w, int(rng.integers(1, 300)), replace=False)) for _ in range(n_groups)]
    table_of = [[0, 1, None][int(rng.integers(0, 3))] for _ in groups]
    objects = make_objects(frame, groups, tables, table_of)
    order = sorted(range(len(groups)), key=lambda i: -len(groups[i]))  # largest first, ties in order
    for obj, i in zip(objects, order):
        own = np.take(pts, groups[i], axis=0)
        assert np.array_equal(obj.indices, groups[i]) and np.array_equal(obj.points, own)
        assert np.array_equal(obj.colors, np.take(colors, groups[i], axis=0))
        assert np.array_equal(obj.centroid, _mean_rows(own)) and obj.table == table_of[i]
        want = (oriented_size(own, tables[table_of[i]].coefficients) if table_of[i] is not None
                else (own.max(axis=0) - own.min(axis=0)).astype(np.float64))
        assert np.array_equal(obj.size, want)
        assert (obj.mask is not None) == organised
