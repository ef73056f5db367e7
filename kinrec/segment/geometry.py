"""Geometry shared by the table-top segmenters: planes, hulls, prisms, Euclidean clusters, object records.

Pure functions over arrays. Points are (N, 3) float32/float64 camera-frame metres; a plane is (4,)
float64 [a, b, c, d] with a unit normal, oriented so the camera (origin) is on its positive side.
"""

from __future__ import annotations

import math
from functools import lru_cache

import cv2
import numpy as np
import open3d as o3d
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError, cKDTree

from kinrec.frame import Frame
from kinrec.segment.types import SceneObject, TablePlane


def orient_plane(coefficients: np.ndarray) -> np.ndarray:
    """(4,) plane scaled to a unit normal and flipped so d > 0 (camera above it), as PCL's prism does."""
    c = np.asarray(coefficients, dtype=np.float64).ravel()[:4]
    c = c / np.linalg.norm(c[:3])
    # d = 0 (plane through the camera) cannot happen for a table; fall back to "normal faces the camera".
    if c[3] < 0 or (c[3] == 0 and c[2] > 0):
        c = -c
    return c


def fit_plane(points: np.ndarray) -> np.ndarray:
    """Least-squares plane through (N >= 3, 3) points (PCL ``optimizeModelCoefficients``), oriented.

    The normal is the eigenvector of the smallest eigenvalue of the points' covariance.
    """
    p = np.asarray(points, dtype=np.float64)
    centroid = p.mean(axis=0)
    q = p - centroid
    _, vecs = np.linalg.eigh(q.T @ q)
    normal = vecs[:, 0]
    return orient_plane(np.append(normal, -normal @ centroid))


def ransac_plane(points: np.ndarray, distance: float, iterations: int, seed: int,
                 refit: bool = True, probability: float = 0.99) -> tuple[np.ndarray, np.ndarray]:
    """Dominant plane of (N, 3) points by RANSAC (PCL ``RandomSampleConsensus`` + ``SACMODEL_PLANE``).

    3-point samples drawn by a NumPy generator seeded with ``seed`` and scored in fixed blocks, so the
    result is the same on every run and any thread count (Open3D's ``segment_plane`` samples in
    parallel threads and is not). At most ``iterations`` samples; fewer once the best plane so far is
    found with ``probability`` (PCL's adaptive stop: k = log(1 - p) / log(1 - w^3), w the best inlier
    share). With ``refit`` the plane is refitted by least squares to the inliers and the inliers
    selected again (PCL ``setOptimizeCoefficients(true)``). Returns the oriented (4,) plane and the
    (N,) bool inlier mask.
    """
    p = np.asarray(points, dtype=np.float64)
    n = len(p)
    if n < 3:
        raise ValueError("a plane needs at least 3 points")
    rng = np.random.default_rng(int(seed))
    best_count, best_plane = -1, None
    needed = float(iterations)
    done = 0
    pf = p.astype(np.float32)
    ones = np.ones(n, dtype=np.float32)  # inliers counted as ones @ (N, m) 0/1: exact below 2^24 points
    while done < min(needed, iterations):
        m = int(min(_RANSAC_BLOCK, iterations - done))
        sample = rng.integers(0, n, size=(m, 3))
        a, b, c = p[sample[:, 0]], p[sample[:, 1]], p[sample[:, 2]]
        normal = np.cross(b - a, c - a)
        norm = np.linalg.norm(normal, axis=1)
        ok = norm > 1e-12  # repeated or collinear points give no plane
        normal[ok] /= norm[ok, None]
        offset = -np.einsum("ij,ij->i", normal, a)
        counts = np.zeros(m, dtype=np.int64)
        if ok.any():
            dist = np.abs(pf @ normal[ok].T.astype(np.float32) + offset[ok].astype(np.float32))
            # A product with ones counts each column (whole numbers: exact), ~5x faster than count_nonzero
            # down the columns of an (N, m) array.
            if n < 1 << 24:
                counts[ok] = (ones @ (dist <= distance).astype(np.float32)).astype(np.int64)
            else:
                counts[ok] = np.count_nonzero(dist <= distance, axis=0)
        k = int(np.argmax(counts))  # the first of equals wins
        if counts[k] > best_count:
            best_count, best_plane = int(counts[k]), np.append(normal[k], offset[k])
            w = best_count / n
            miss = 1.0 - w ** 3
            needed = iterations if miss >= 1.0 else (0.0 if miss <= 0.0 else
                                                    math.log(1.0 - probability) / math.log(miss))
        done += m
    if best_plane is None or best_count < 3:
        raise ValueError("no plane among degenerate points")
    plane = orient_plane(best_plane)
    inliers = np.abs(dot3(p, plane[:3]) + plane[3]) <= distance
    if refit and inliers.sum() >= 3:
        plane = fit_plane(p[inliers])
        inliers = np.abs(dot3(p, plane[:3]) + plane[3]) <= distance
    return plane, inliers


_RANSAC_BLOCK = 16  # hypotheses scored together: one (N, 16) distance matrix per block


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross costs ~50x more for single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def plane_basis(normal: np.ndarray) -> np.ndarray:
    """(2, 3) float64 orthonormal in-plane axes (u, v) for a unit normal; u has no y component when the
    normal is not along y, so u runs left-right in the camera image for a table seen from above.

    Read-only: one frame asks for the table's axes once per piece and object, so they are remembered."""
    return _plane_basis(np.ascontiguousarray(normal, dtype=np.float64).ravel()[:3].tobytes())


@lru_cache(maxsize=64)
def _plane_basis(normal: bytes) -> np.ndarray:
    """``plane_basis`` of the normal given as its three float64 bytes (so -0.0 and 0.0 stay apart)."""
    n = np.frombuffer(normal, dtype=np.float64)
    helper = np.array([0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = _cross(helper, n)
    u /= math.sqrt(u @ u)
    basis = np.stack([u, _cross(n, u)])
    basis.setflags(write=False)
    return basis


def project_to_plane(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """(N, 3) points moved along the normal onto the plane (PCL ``ProjectInliers``)."""
    p = np.asarray(points, dtype=np.float64)
    return p - np.outer(dot3(p, plane[:3]) + plane[3], plane[:3])


def dot3(points: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """(N,) points @ vector for (N, 3) points, column by column (several times faster than NumPy's
    matmul for a 3-vector), in the points' dtype."""
    v = np.asarray(vector, dtype=np.float64)
    dt = points.dtype.type
    return points[:, 0] * dt(v[0]) + points[:, 1] * dt(v[1]) + points[:, 2] * dt(v[2])


def plane_coordinates(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """(N, 2) float64 coordinates of the points' projections in the plane's (u, v) basis."""
    return np.stack(plane_uv(points, plane), axis=1)


def plane_uv(points: np.ndarray, plane: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two columns of ``plane_coordinates`` as separate contiguous (N,) float64 arrays (the same
    floats: float32 points are widened column by column instead of as one (N, 3) copy)."""
    basis = plane_basis(plane[:3])
    p = np.asarray(points)
    if p.dtype != np.float32:
        p = np.asarray(p, dtype=np.float64)
    return _dot3_f64(p, basis[0]), _dot3_f64(p, basis[1])


def _dot3_f64(points: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """``dot3`` of float32 or float64 (N, 3) points in float64 (a float32 column times a float64 scalar
    is computed in float64, as after widening the points)."""
    v = np.asarray(vector, dtype=np.float64)
    out = points[:, 0] * v[0]
    out += points[:, 1] * v[1]
    out += points[:, 2] * v[2]
    return out


def convex_hull_on_plane(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """(M, 3) float32 vertices, in order, of the 2-D convex hull of the points projected onto the plane
    (PCL ``ConvexHull`` with ``setDimension(2)``; SciPy's Qhull in plane coordinates)."""
    p = np.asarray(points, dtype=np.float64)
    basis = plane_basis(plane[:3])
    u, v = plane_uv(p, plane)
    uv = np.stack([u, v], axis=1)
    if len(uv) >= 64:  # Qhull on the points that can be vertices only (the same polygon)
        uv = uv[_hull_candidate_index(u, v)]
    try:
        hull = ConvexHull(uv)
    except (QhullError, ValueError):
        return np.zeros((0, 3), dtype=np.float32)
    verts = uv[hull.vertices]  # counter-clockwise for 2-D input
    origin = -plane[3] * plane[:3]  # the plane's point closest to the camera
    return (origin + verts @ basis).astype(np.float32)


def in_prism(points: np.ndarray, table: TablePlane, height_min: float, height_max: float) -> np.ndarray:
    """(N,) bool: points whose height above the table is in [min, max] and whose projection falls inside
    the table's convex hull (PCL ``ExtractPolygonalPrismData``)."""
    p = np.asarray(points, dtype=np.float64)
    h = dot3(p, table.coefficients[:3]) + table.coefficients[3]
    keep = (h >= height_min) & (h <= height_max)
    if len(table.hull) < 3:
        return np.zeros(len(p), dtype=bool)
    inside = points_in_hull_2d(plane_coordinates(p[keep], table.coefficients),
                               plane_coordinates(table.hull, table.coefficients))
    keep[np.flatnonzero(keep)[~inside]] = False
    return keep


def hull_equations(uv: np.ndarray) -> np.ndarray | None:
    """(F, 3) float64 facets (a, b, c) of the 2-D convex hull of (M, 2) points, a u + b v + c <= 0
    inside (Qhull), or None for a degenerate set."""
    try:
        return ConvexHull(hull_candidates(np.asarray(uv, dtype=np.float64))).equations
    except (QhullError, ValueError):
        return None


def points_in_hull_2d(uv: np.ndarray | tuple[np.ndarray, np.ndarray], hull_uv: np.ndarray,
                      equations: np.ndarray | None = None) -> np.ndarray:
    """(N,) bool: 2-D points inside the convex polygon with vertices ``hull_uv`` (M, 2), any winding
    (or, given, of the hull's ``hull_equations``). uv: (N, 2), or its two columns (``plane_uv``)."""
    eq = hull_equations(hull_uv) if equations is None else equations
    if eq is None:
        return np.zeros(len(uv), dtype=bool)
    u, v = (uv if isinstance(uv, tuple) else (np.ascontiguousarray(uv[:, 0]), np.ascontiguousarray(uv[:, 1])))
    inside = np.ones(len(u), dtype=bool)
    todo = None
    if len(u) > 256:
        # The points in a box well inside the polygon pass every facet test: only the rest are tested.
        box = _box_in_facets(np.asarray(hull_uv, dtype=np.float64), eq)
        if box is not None:
            u0, u1, v0, v1 = box
            todo = np.flatnonzero(~((u > u0) & (u < u1) & (v > v0) & (v < v1)))
            u, v = u[todo], v[todo]
    test = np.ones(len(u), dtype=bool)
    for a, b, c in eq:  # one facet at a time: far faster than an (N, F) array and a reduction
        test &= u * a + v * b <= 1e-9 - c
    if todo is None:
        return test
    inside[todo] = test
    return inside


_BOX_SHRINK = np.array([0.9, 0.8, 0.7, 0.6, 0.5, 0.4])


def _box_in_facets(vertices: np.ndarray, equations: np.ndarray) -> tuple[float, float, float, float] | None:
    """(u0, u1, v0, v1) of an axis-aligned box inside the convex polygon of (F, 3) facets a u + b v + c
    <= 0 by a margin of 1e-6 of its size at every corner, far above the rounding of the facet tests (so
    every point in the box passes ``points_in_hull_2d``'s tests exactly), or None. The box is the
    vertices' bounding box shrunk about its centre (``_BOX_SHRINK``, as little as the corners allow)."""
    if len(vertices) < 3:
        return None
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    size = float((hi - lo).max())
    if not size > 0:
        return None
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    b0 = centre - _BOX_SHRINK[:, None] * half
    b1 = centre + _BOX_SHRINK[:, None] * half
    cu = np.stack([b0[:, 0], b1[:, 0], b1[:, 0], b0[:, 0]], axis=1)[:, :, None]  # (S, 4, 1)
    cv = np.stack([b0[:, 1], b0[:, 1], b1[:, 1], b1[:, 1]], axis=1)[:, :, None]
    a, b, c = equations[:, 0], equations[:, 1], equations[:, 2]
    ok = (cu * a + cv * b <= -c - 1e-6 * size).all(axis=(1, 2))
    if not ok.any():
        return None
    k = int(np.argmax(ok))
    return float(b0[k, 0]), float(b1[k, 0]), float(b0[k, 1]), float(b1[k, 1])


def euclidean_clusters(points: np.ndarray, tolerance: float, min_size: int = 1,
                       max_size: int | None = None) -> list[np.ndarray]:
    """Connected components of the "closer than ``tolerance``" graph (PCL ``EuclideanClusterExtraction``).

    points: (N, 3) or (N, 2). Returns index arrays (int64, ascending) of the clusters with
    min_size <= size <= max_size, largest first (ties by smallest index).

    Exact. Where points have many neighbours within the tolerance (more than 2 x ``_KNN`` on a sample),
    listing every close pair gets costly, so the edges to each point's ``_KNN`` nearest neighbours give
    sub-clusters first, and two sub-clusters are then joined whenever any of their points are within
    the tolerance (a kd-tree query per sub-cluster against its neighbours).
    """
    p = np.asarray(points, dtype=np.float64)
    n = len(p)
    if n == 0:
        return []
    tree = cKDTree(p)
    sample = p[:: max(1, n // 64)]
    if tree.query_ball_point(sample, tolerance, return_length=True).mean() <= 2 * _KNN:
        # Sparse enough: every close pair, directly.
        pairs = tree.query_pairs(tolerance, output_type="ndarray")
        graph = coo_matrix((np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        return groups_by_label(connected_components(graph, directed=False)[1], min_size, max_size)
    k = min(_KNN, n)
    dist, nbr = tree.query(p, k=k, distance_upper_bound=tolerance)
    dist, nbr = np.atleast_2d(dist), np.atleast_2d(nbr)
    close = np.isfinite(dist)
    rows = np.repeat(np.arange(n), k).reshape(n, k)
    graph = coo_matrix((np.ones(int(close.sum()), dtype=np.int8), (rows[close], nbr[close])), shape=(n, n))
    n_sub, labels = connected_components(graph, directed=False)
    if n_sub > 1:
        labels = _join_close_components(p, labels, n_sub, tolerance)
    return groups_by_label(labels, min_size, max_size)


_KNN = 8


def _join_close_components(p: np.ndarray, labels: np.ndarray, n_sub: int, tolerance: float) -> np.ndarray:
    """Merge components of ``labels`` that have points within ``tolerance`` (exact; union-find)."""
    parent = np.arange(n_sub)

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return int(i)

    members = groups_by_label(labels)
    comp_of = [int(labels[g[0]]) for g in members]
    lo = np.array([p[g].min(axis=0) for g in members])
    hi = np.array([p[g].max(axis=0) for g in members])
    trees: dict[int, cKDTree] = {}
    for a in range(len(members)):
        # Only components whose boxes come within the tolerance can touch.
        gap = np.maximum(0.0, np.maximum(lo[a] - hi, lo - hi[a]))
        near = np.flatnonzero(np.sqrt((gap ** 2).sum(axis=1)) <= tolerance)
        for b in near[near > a]:
            ra, rb = find(comp_of[a]), find(comp_of[b])
            if ra == rb:
                continue
            small, big = (a, b) if len(members[a]) <= len(members[b]) else (b, a)
            if big not in trees:
                trees[big] = cKDTree(p[members[big]])
            d, _ = trees[big].query(p[members[small]], k=1, distance_upper_bound=tolerance)
            if np.isfinite(d).any():
                parent[ra] = rb
    return np.array([find(int(c)) for c in range(n_sub)])[labels]


def groups_by_label(labels: np.ndarray, min_size: int = 1, max_size: int | None = None) -> list[np.ndarray]:
    """Index arrays of equal non-negative labels, filtered by size, largest first (ties: lowest index)."""
    labels = np.asarray(labels).ravel()
    idx = np.flatnonzero(labels >= 0)
    if len(idx) == 0:
        return []
    lab = labels[idx]
    # A stable order is unique: sort 16-bit copies when they fit (NumPy sorts those by radix).
    small = lab.dtype.kind in "iu" and int(lab.max()) < np.iinfo(np.int16).max
    order = np.argsort(lab.astype(np.int16) if small else lab, kind="stable")
    lab_sorted = lab[order]
    starts = np.flatnonzero(np.r_[True, lab_sorted[1:] != lab_sorted[:-1]])
    groups = np.split(idx[order], starts[1:])
    groups = [g for g in groups if len(g) >= min_size and (max_size is None or len(g) <= max_size)]
    groups.sort(key=lambda g: (-len(g), g[0]))
    return groups


def hull_candidates(uv: np.ndarray) -> np.ndarray:
    """(M, 2) the points of (N, 2) ``uv`` that may be convex-hull vertices: those not strictly inside the
    octagon of the extreme points in 8 directions (Akl-Toussaint); exact, and usually M << N."""
    if len(uv) < 64:
        return uv
    return uv[_hull_candidate_index(np.ascontiguousarray(uv[:, 0]), np.ascontiguousarray(uv[:, 1]))]


def _hull_candidate_index(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(M,) ascending indices of the ``hull_candidates`` among the points (u, v) ((N,) contiguous
    columns, N >= 64).

    The 8 edge tests run as one (E, 2) @ (2, N) product: the cross product of edge a -> b with p - a,
    du (v - a_v) - dv (u - a_u), rearranged as du v - dv u + (dv a_u - du a_v). Its rounding (~1e-16 of
    the coordinates) lies far below the 1e-9 margin, so a point on or outside the octagon is never
    taken for one strictly inside it."""
    ext = _extremes_8(u, v)
    au, av = u[ext], v[ext]  # counter-clockwise extremes
    du, dv = au[_NEXT_8] - au, av[_NEXT_8] - av  # edge k: extreme k -> k + 1
    edge = (du != 0) | (dv != 0)  # an extreme that is also the next one spans no edge
    if not edge.all():
        du, dv, au, av = du[edge], dv[edge], au[edge], av[edge]
    cross = np.stack([-dv, du], axis=1) @ np.stack([u, v])  # (E, N)
    cross += (dv * au - du * av)[:, None]
    strictly_inside = np.logical_and.reduce(cross > (1e-9 * (np.abs(du) + np.abs(dv)))[:, None], axis=0)
    return np.flatnonzero(~strictly_inside)


_NEXT_8 = np.array([1, 2, 3, 4, 5, 6, 7, 0])


def _extremes_8(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(8,) int indices of the first points (u, v) ((N,) columns) farthest along the directions (1, 0),
    (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), counter-clockwise.

    Along (-1, 1) the farthest point is the one with the least u - v, and so on: one pass per direction
    over contiguous columns instead of an (N, 8) product (the sums are the same floats, ties go to the
    first point either way)."""
    s, d = u + v, u - v
    return np.array([u.argmax(), s.argmax(), v.argmax(), d.argmin(), u.argmin(), s.argmin(), v.argmin(),
                     d.argmax()])


def oriented_size(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """(3,) float64 [width, depth, height] of an object on a plane: the minimum-area rectangle of the
    points projected on the plane (OpenCV ``minAreaRect``; width >= depth) and the highest point."""
    p = np.asarray(points)
    if p.dtype != np.float32:
        p = np.asarray(p, dtype=np.float64)
    if len(p) == 0:
        return np.zeros(3)
    u, v = plane_uv(p, plane)
    return _footprint_size(u, v, float((_dot3_f64(p, plane[:3]) + plane[3]).max()))


def _footprint_size(u: np.ndarray, v: np.ndarray, top: float) -> np.ndarray:
    """``oriented_size`` of (N >= 1,) contiguous float64 plane coordinates (u, v) and the height ``top``
    of the highest point."""
    if len(u) >= 64:
        keep = _hull_candidate_index(u, v)
        u, v = u[keep], v[keep]
    uv = np.stack([u, v], axis=1).astype(np.float32)
    (_, _), (a, b), _ = cv2.minAreaRect(uv.reshape(-1, 1, 2))
    return np.array([max(a, b), min(a, b), max(0.0, top)], dtype=np.float64)


def make_objects(frame: Frame, groups: list[np.ndarray], tables: list[TablePlane],
                 table_of: list[int | None] | None = None) -> list[SceneObject]:
    """``SceneObject`` records for index groups into ``frame`` (full resolution), largest first.

    ``table_of[i]`` is the table index of group i (default: 0 when there is a table). Objects get
    ``index`` = rank, a pixel mask and inclusive bbox when the frame is organised.

    The points and colours of all objects are gathered at once, and the plane coordinates and heights
    of the objects on each table computed at once (each object's points and colours are its own rows
    of those arrays; the same values as object by object).
    """
    if table_of is None:
        table_of = [0 if tables else None] * len(groups)
    order = sorted(range(len(groups)), key=lambda i: (-len(groups[i]), int(groups[i].min(initial=0))))
    idxs = []
    for i in order:
        idx = np.asarray(groups[i], dtype=np.int64)
        if len(idx) > 1 and not (idx[1:] > idx[:-1]).all():  # the segmenters mostly hand them sorted
            idx = np.sort(idx)
        idxs.append(idx)
    if not idxs:
        return []
    ends = np.cumsum([len(idx) for idx in idxs]).tolist()
    spans = list(zip([0, *ends[:-1]], ends))
    all_idx = np.concatenate(idxs)
    pts_all = np.take(frame.points, all_idx, axis=0)
    colors_all = None if frame.colors is None else np.take(frame.colors, all_idx, axis=0)
    sizes: list[np.ndarray | None] = [None] * len(order)
    for t in sorted({table_of[i] for i in order if table_of[i] is not None}):
        ranks = [r for r, i in enumerate(order) if table_of[i] == t and spans[r][1] > spans[r][0]]
        if not ranks:
            continue
        plane = tables[t].coefficients
        on = np.concatenate([np.arange(*spans[r]) for r in ranks]) if len(ranks) < len(order) else None
        p = pts_all if on is None else pts_all[on]
        if p.dtype != np.float32:
            p = np.asarray(p, dtype=np.float64)
        u, v = plane_uv(p, plane)
        height = _dot3_f64(p, plane[:3]) + plane[3]
        cut = np.cumsum([0] + [spans[r][1] - spans[r][0] for r in ranks]).tolist()
        tops = np.maximum.reduceat(height, cut[:-1])
        for k, r in enumerate(ranks):
            s0, s1 = cut[k], cut[k + 1]
            sizes[r] = _footprint_size(u[s0:s1], v[s0:s1], float(tops[k]))
    objects = []
    for rank, (i, idx, (s0, s1)) in enumerate(zip(order, idxs, spans)):
        pts = pts_all[s0:s1]
        t = table_of[i]
        if t is not None:
            size = sizes[rank] if sizes[rank] is not None else np.zeros(3)
        else:
            size = (pts.max(axis=0) - pts.min(axis=0)).astype(np.float64)
        mask = bbox = None
        if frame.shape is not None:
            h, w = frame.shape
            mask = np.zeros(h * w, dtype=bool)
            mask[idx] = True
            mask = mask.reshape(h, w)
            cols = idx % w  # idx ascending: the first and last rows are those of idx[0] and idx[-1]
            bbox = (int(cols.min()), int(idx[0] // w), int(cols.max()), int(idx[-1] // w))
        objects.append(SceneObject(
            index=rank, indices=idx, points=pts,
            colors=None if colors_all is None else colors_all[s0:s1],
            centroid=_mean_rows(pts), size=size, table=t, mask=mask, bbox=bbox))
    return objects


def _mean_rows(points: np.ndarray) -> np.ndarray:
    """(3,) float64 mean of (N, 3) points: the same floats as ``points.astype(np.float64).mean(axis=0)``,
    which adds the rows one after the other in float64 (NumPy sums pairwise only along the contiguous
    axis), here as three running sums along the rows of one (3, N) float64 copy, several times faster
    than that strided reduction."""
    if len(points) == 0:
        return points.astype(np.float64).mean(axis=0)
    total = np.cumsum(points.T.astype(np.float64), axis=1)[:, -1]  # accumulate: strictly in order
    return total / len(points)


def voxel_centroids(points: np.ndarray, leaf: float) -> np.ndarray:
    """(M, 3) float64 centroids of the occupied ``leaf``-sized voxels (PCL ``VoxelGrid``; Open3D)."""
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64)))
    return np.asarray(cloud.voxel_down_sample(leaf).points)
