"""Surface normals of point clouds: PCL's ``NormalEstimation`` (unorganised, radius or k neighbours)
and a fast covariance-over-a-pixel-window estimator for organised (H, W) frames.

Both fit a plane to each point's neighbourhood: the normal is the eigenvector of the smallest
eigenvalue of the neighbourhood's covariance matrix (PCL's ``computePointNormal`` with
``pcl::eigen33``), flipped to face the viewpoint (``flipNormalTowardsViewpoint``).
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from kinrec.features._pair import as_xyz

F32 = np.float32


def _smallest_eigenvectors(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvector and eigenvalue of the smallest eigenvalue of symmetric PSD 3x3 matrices.

    cov: (N, 6) float64 upper triangles [xx, xy, xz, yy, yz, zz]. Returns ((N, 3) unit vectors,
    (N,) eigenvalues). Closed form as ``pcl::eigen33``: roots of the characteristic cubic on the
    matrix scaled to [-1, 1], then the eigenvector as the longest cross product of two rows of
    (A - lambda I). Vectorised, so much faster than a batched LAPACK ``eigh`` on 3x3 matrices.
    """
    scale = np.abs(cov).max(axis=1)
    scale[scale <= np.finfo(np.float64).tiny] = 1.0
    a = cov / scale[:, None]
    m00, m01, m02, m11, m12, m22 = a.T
    c0 = (m00 * m11 * m22 + 2.0 * m01 * m02 * m12 - m00 * m12 * m12 - m11 * m02 * m02
          - m22 * m01 * m01)
    c1 = m00 * m11 - m01 * m01 + m00 * m22 - m02 * m02 + m11 * m22 - m12 * m12
    c2 = m00 + m11 + m22
    c2_3 = c2 / 3.0
    a_3 = np.minimum((c1 - c2 * c2_3) / 3.0, 0.0)
    half_b = 0.5 * (c0 + c2_3 * (2.0 * c2_3 * c2_3 - c1))
    q = np.minimum(half_b * half_b + a_3 * a_3 * a_3, 0.0)
    rho = np.sqrt(-a_3)
    theta = np.arctan2(np.sqrt(-q), half_b) / 3.0
    cos_t, sin_t = np.cos(theta), np.sin(theta)
    lam = np.minimum(np.minimum(c2_3 + 2.0 * rho * cos_t, c2_3 - rho * (cos_t + np.sqrt(3.0) * sin_t)),
                     c2_3 - rho * (cos_t - np.sqrt(3.0) * sin_t))
    # One root ~0 (or a negative round-off): PCL solves the quadratic for the other two; the
    # smallest is then 0.
    lam = np.where((np.abs(c0) < np.finfo(np.float64).eps) | (lam <= 0), 0.0, lam)
    d00, d11, d22 = m00 - lam, m11 - lam, m22 - lam
    # cross products of the rows (r0 x r1, r0 x r2, r1 x r2) of A - lambda I, written out
    v1 = (m01 * m12 - m02 * d11, m02 * m01 - d00 * m12, d00 * d11 - m01 * m01)
    v2 = (m01 * d22 - m02 * m12, m02 * m02 - d00 * d22, d00 * m12 - m01 * m02)
    v3 = (d11 * d22 - m12 * m12, m12 * m02 - m01 * d22, m01 * m12 - d11 * m02)
    len1, len2, len3 = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2] for c in (v1, v2, v3))
    use1 = (len1 >= len2) & (len1 >= len3)  # ties -> the first, as PCL's if-chain
    use2 = ~use1 & (len2 >= len3)
    vec = np.empty((len(a), 3))
    for k in range(3):
        vec[:, k] = np.where(use1, v1[k], np.where(use2, v2[k], v3[k]))
    with np.errstate(invalid="ignore", divide="ignore"):
        vec /= np.sqrt(np.where(use1, len1, np.where(use2, len2, len3)))[:, None]
    return vec, lam * scale


def _orient(normals: np.ndarray, points: np.ndarray, viewpoint: np.ndarray) -> np.ndarray:
    """Flip normals so that (vp - p) . n >= 0 (``pcl::flipNormalTowardsViewpoint``)."""
    flip = np.einsum("ij,ij->i", viewpoint[None] - points, normals) < 0
    normals[flip] *= -1
    return normals


def radius_pairs(points: np.ndarray, radius: float, *, tree: cKDTree | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unique neighbour pairs (i < j) closer than ``radius`` by the test of PCL's kd-tree.

    PCL's FLANN tree (``L2_Simple<float>``) keeps a neighbour when the float32 squared distance
    ``(dx^2 + dy^2) + dz^2`` is below ``float(radius^2)``; the SciPy tree is queried a hair wider,
    then that test is applied, so the neighbourhoods are PCL's exactly.

    Parameters
    ----------
    points
        (N, 3) float32. tree: a ``cKDTree`` over them to reuse.

    Returns
    -------
    ``(i, j, d2)``: (P,) int64, (P,) int64 and (P,) float32 squared distances.
    """
    pts32 = as_xyz(points)
    tree = cKDTree(pts32) if tree is None else tree
    pairs = tree.query_pairs(radius * (1 + 1e-5) + 1e-9, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    # One gather per side: each padded point viewed as one 16-byte item.
    p4 = np.zeros((len(pts32), 4), dtype=F32)
    p4[:, :3] = pts32
    items = p4.view(np.complex128).ravel()
    d = items.take(j).view(F32).reshape(-1, 4) - items.take(i).view(F32).reshape(-1, 4)
    d *= d
    d2 = (d[:, 0] + d[:, 1]) + d[:, 2]
    keep = d2 < F32(radius * radius)
    return i[keep], j[keep], d2[keep]


# Above this many points the neighbour pairs are not all held at once (24 GB at 1 M dense points):
# the neighbourhoods are gathered a chunk of query points at a time, about _CHUNK_NEIGHBOURS at once.
_PAIRS_MAX_POINTS = 200_000
_CHUNK_NEIGHBOURS = 2_000_000


def _radius_sums_chunked(pts32: np.ndarray, radius: float, tree: cKDTree, feats: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Per point: neighbour count and the sum of ``feats`` over its radius neighbourhood (itself included).

    The same neighbourhoods as ``radius_pairs`` (PCL's float32 test, the same slightly wider query),
    found a chunk of points at a time, so memory stays bounded whatever the density. Returns (N,)
    float64 counts and (N, F) float64 sums.
    """
    n = len(pts32)
    wide = radius * (1 + 1e-5) + 1e-9
    limit = F32(radius * radius)
    count = np.zeros(n)
    sums = np.zeros_like(feats)
    # Chunk size from the density of a sample: about _CHUNK_NEIGHBOURS neighbours per chunk.
    sample = pts32[:: max(1, n // 1000)]
    per_point = max(1.0, float(np.mean(tree.query_ball_point(sample, wide, return_length=True))))
    step = int(max(256, _CHUNK_NEIGHBOURS // per_point))
    for start in range(0, n, step):
        query = pts32[start:start + step]
        found = cKDTree(query).sparse_distance_matrix(tree, wide, output_type="ndarray")
        i, j = found["i"].astype(np.intp), found["j"].astype(np.intp)
        del found
        d = pts32[j] - query[i]
        d *= d
        keep = ((d[:, 0] + d[:, 1]) + d[:, 2]) < limit
        i, j = i[keep], j[keep]
        count[start:start + len(query)] = np.bincount(i, minlength=len(query))
        for c in range(feats.shape[1]):
            sums[start:start + len(query), c] = np.bincount(i, weights=feats[j, c], minlength=len(query))
    return count, sums


def estimate_normals(points: np.ndarray, *, radius: float | None = None, k: int | None = None,
                     viewpoint: tuple[float, float, float] | np.ndarray = (0.0, 0.0, 0.0),
                     tree: cKDTree | None = None) -> np.ndarray:
    """Normals of an unorganised cloud, as ``pcl::NormalEstimation`` (one thread, ``setViewPoint``).

    Parameters
    ----------
    points
        (N, 3) float32 finite points.
    radius
        neighbourhood radius (m), neighbours closer than it, the point itself included
        (``setRadiusSearch``). Exactly one of ``radius`` and ``k`` must be given.
    k
        number of nearest neighbours instead (``setKSearch``), the point itself included.
    viewpoint
        (3,) sensor position; each normal is flipped to face it.
    tree
        a ``scipy.spatial.cKDTree`` over ``points`` to reuse (e.g. shared with FPFH).

    Returns
    -------
    (N, 3) float32 unit normals; NaN rows where the neighbourhood has fewer than 3 points
        (PCL's rule) or is degenerate.
    """
    if (radius is None) == (k is None):
        raise ValueError("give exactly one of radius and k")
    pts32 = as_xyz(points)
    n = len(pts32)
    if n == 0:
        return np.zeros((0, 3), dtype=F32)
    # Centre the cloud: the covariance sums below are then well conditioned in float64.
    origin = pts32.mean(axis=0, dtype=np.float64)
    p = pts32.astype(np.float64) - origin
    tree = cKDTree(pts32) if tree is None else tree
    feats = np.concatenate([p, p[:, [0, 0, 0, 1, 1, 2]] * p[:, [0, 1, 2, 1, 2, 2]]], axis=1)  # (N, 9)
    if radius is not None and n > _PAIRS_MAX_POINTS:
        count, sums = _radius_sums_chunked(pts32, float(radius), tree, feats)
    elif radius is not None:
        i, j, _ = radius_pairs(pts32, float(radius), tree=tree)
        adj = sparse.coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
        # self + upper + lower triangle of the symmetric neighbourhood relation
        count = 1.0 + np.bincount(i, minlength=n) + np.bincount(j, minlength=n)
        sums = feats + adj @ feats + adj.T @ feats
    else:
        kk = min(int(k), n)
        _, idx = tree.query(pts32, k=kk)
        idx = np.asarray(idx).reshape(n, kk)
        count = np.full(n, kk, dtype=np.float64)
        sums = feats[idx].sum(axis=1)
    mean = sums[:, :3] / count[:, None]
    second = sums[:, 3:] / count[:, None]
    cov = second - mean[:, [0, 0, 0, 1, 1, 2]] * mean[:, [0, 1, 2, 1, 2, 2]]
    normals, _ = _smallest_eigenvectors(cov)
    normals = _orient(normals, pts32.astype(np.float64), np.asarray(viewpoint, dtype=np.float64))
    normals[count < 3] = np.nan
    return normals.astype(F32)


def organized_normals(points: np.ndarray, shape: tuple[int, int] | None = None, *, window: int = 9,
                      max_depth_change: float = 0.02, min_valid: int = 6,
                      viewpoint: tuple[float, float, float] | np.ndarray = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Fast normals of an organised frame: the covariance of a square pixel window.

    Pixel p's neighbourhood is the valid points of its ``window`` x ``window`` pixel window whose
    depth differs from p's by at most ``max_depth_change * z_p`` (a fraction of the depth, since
    Kinect depth noise grows with distance: 0.02 is 2 cm at 1 m); so a neighbourhood never spans a
    depth discontinuity (the role of ``setMaxDepthChangeFactor`` in PCL's
    ``IntegralImageNormalEstimation``). Where the whole window is within that band (most pixels)
    the sums come from box filters (OpenCV, constant time per pixel); only pixels near a
    discontinuity gather their window explicitly. A 640x480 frame takes tens of milliseconds.

    Parameters
    ----------
    points
        (H, W, 3) or (H*W, 3) float32, NaN where there is no depth.
    shape
        (H, W) when ``points`` is flat.
    window
        odd window size in pixels (9 px is about 1.7 cm at 1 m).
    max_depth_change
        allowed depth difference to the centre, as a fraction of its depth.
    min_valid
        fewer neighbourhood points than this gives a NaN normal.
    viewpoint
        (3,) the normals are flipped to face it (the camera).

    Returns
    -------
    (H*W, 3) float32 unit normals in pixel order (row-major), NaN where invalid.
    """
    import cv2

    if window < 3 or window % 2 == 0:
        raise ValueError(f"window must be odd and >= 3, not {window}")
    pts = np.asarray(points, dtype=F32)
    if pts.ndim == 2:
        if shape is None:
            raise ValueError("flat points need shape=(H, W)")
        pts = pts.reshape(shape[0], shape[1], 3)
    h, w = pts.shape[:2]
    out = np.full((h * w, 3), np.nan)
    valid = np.isfinite(pts).all(axis=2)
    if not valid.any():
        return out.astype(F32)
    r = window // 2
    centre = pts[valid].mean(axis=0, dtype=np.float64)
    p = np.where(valid[..., None], pts - centre, 0).astype(np.float64)  # centred: well conditioned
    z = np.where(valid, pts[..., 2], np.nan).astype(F32)
    tol = (max_depth_change * z).astype(F32)
    kernel = np.ones((window, window), np.uint8)
    zmax = cv2.dilate(np.where(valid, z, -np.inf).astype(F32), kernel, borderType=cv2.BORDER_CONSTANT,
                      borderValue=-np.inf)
    zmin = cv2.erode(np.where(valid, z, np.inf).astype(F32), kernel, borderType=cv2.BORDER_CONSTANT,
                     borderValue=np.inf)
    smooth = valid & (zmax - z <= tol) & (z - zmin <= tol)

    upper = ([0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2])
    x, y, zc = p[..., 0], p[..., 1], p[..., 2]
    feats = np.stack([valid.astype(np.float64), x, y, zc, x * x, x * y, x * zc, y * y, y * zc, zc * zc],
                     axis=-1)  # (H, W, 10): count, x, y, z, xx, xy, xz, yy, yz, zz
    box = cv2.boxFilter(feats, -1, (window, window), normalize=False, borderType=cv2.BORDER_CONSTANT)
    sums = box.reshape(-1, 10)[np.flatnonzero(smooth.ravel())]
    flat_smooth = np.flatnonzero(smooth.ravel())

    # Pixels near a discontinuity: gather the window (padded image, flat offsets) and mask by depth.
    edge = np.flatnonzero((valid & ~smooth).ravel())
    if len(edge):
        wp = w + 2 * r
        fp = np.zeros(((h + 2 * r) * wp, 10))
        fp.reshape(h + 2 * r, wp, 10)[r:r + h, r:r + w] = feats
        zp = np.full((h + 2 * r) * wp, np.nan, dtype=F32)
        zp.reshape(h + 2 * r, wp)[r:r + h, r:r + w] = z
        dy, dx = np.mgrid[-r:r + 1, -r:r + 1]
        offsets = (dy * wp + dx).ravel()
        ey, ex = np.divmod(edge, w)
        centre_idx = (ey + r) * wp + ex + r
        edge_sums = np.zeros((len(edge), 10))
        for chunk in range(0, len(edge), 4096):  # bounded memory
            sl = slice(chunk, chunk + 4096)
            nb = centre_idx[sl, None] + offsets[None]
            zc = z.ravel().take(edge[sl])
            ok = np.abs(zp.take(nb) - zc[:, None]) <= tol.ravel().take(edge[sl])[:, None]  # NaN -> False
            # np.take: much faster than fancy indexing for row gathers
            edge_sums[sl] = np.matmul(ok.astype(np.float64)[:, None, :], np.take(fp, nb, axis=0))[:, 0]
        sums = np.concatenate([sums, edge_sums])
        flat_smooth = np.concatenate([flat_smooth, edge])

    count = sums[:, 0]
    keep = count >= min_valid
    idx, sums, count = flat_smooth[keep], sums[keep], count[keep]
    mean = sums[:, 1:4] / count[:, None]
    cov = sums[:, 4:] / count[:, None] - mean[:, upper[0]] * mean[:, upper[1]]
    normals, _ = _smallest_eigenvectors(cov)
    out[idx] = _orient(normals, pts.reshape(-1, 3)[idx].astype(np.float64),
                       np.asarray(viewpoint, dtype=np.float64))
    return out.astype(F32)
