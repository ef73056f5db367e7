"""Fast Point Feature Histograms (Rusu et al., "Fast Point Feature Histograms (FPFH) for 3D
Registration", ICRA 2009) as ``pcl::FPFHEstimation<PointXYZ, Normal, FPFHSignature33>`` in PCL 1.13.

What PCL computes (and this module, see the reference README section 1), for each point p with radius
neighbours N(p) (k of them, p included):

- SPFH(p): for each q in N(p), q != p, the pair features (p, n_p, q, n_q); f1 -> floor(11 (f1 + pi)
  / (2 pi)), f2, f3 -> floor(11 (f + 1) / 2), clamped to 0..10; each pair adds 100 / (k - 1).
- FPFH(p) = sum over q in N(p) with d^2(p, q) > 0 of SPFH(q) / d^2(p, q): the weight is the inverse
  *squared* distance, and p's own SPFH is not added (unlike the paper's formula). Each 11-bin block
  is then scaled to sum to 100.

SPFH bins are PCL's float32 values exactly (sequential sums, PCL's neighbourhood test); the weighted
sum is done in float64, so FPFH differs from PCL's float accumulation in the last digits only.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from kinrec.features._normals import radius_pairs
from kinrec.features._pair import F32, as_xyz, pair_features_soa
from kinrec.features._vfh import _D_PI

N_BINS = 11
FPFH_SIZE = 3 * N_BINS  # 33
_CHUNK = 1 << 13
_BLOCK = 1 << 20


def _spfh_bins(f1: np.ndarray, f2: np.ndarray, f3: np.ndarray) -> np.ndarray:
    """(M, 3) int64 bins of the three features (PCL's formulas in double, clamped)."""
    b1 = np.floor(N_BINS * ((f1.astype(np.float64) + np.pi) * _D_PI))
    b2 = np.floor(N_BINS * ((f2.astype(np.float64) + 1.0) * 0.5))
    b3 = np.floor(N_BINS * ((f3.astype(np.float64) + 1.0) * 0.5))
    return np.clip(np.stack([b1, b2, b3], axis=1), 0, N_BINS - 1).astype(np.int64)


def _sequential_table(others: np.ndarray, max_count: int) -> tuple[np.ndarray, np.ndarray]:
    """Float32 value after c additions of 100/(k-1), for each distinct k-1 in ``others``.

    Returns (table (K, max_count + 1) float32, row (N,) index of each point's k-1 in the table).
    """
    uniq, row = np.unique(others, return_inverse=True)
    with np.errstate(divide="ignore"):
        incr = (F32(100.0) / uniq.astype(F32)).astype(F32)
    table = np.zeros((len(uniq), max_count + 1), dtype=F32)
    if max_count > 0:
        steps = np.broadcast_to(incr[:, None], (len(uniq), max_count))
        table[:, 1:] = np.cumsum(steps, axis=1, dtype=F32)  # sequential, like PCL's `+=`
    return table, row


def spfh(points: np.ndarray, normals: np.ndarray, *, radius: float = 0.03,
         tree: cKDTree | None = None, _pairs: tuple | None = None) -> np.ndarray:
    """Simplified Point Feature Histograms of every point (PCL's ``computePointSPFHSignature``).

    Parameters
    ----------
    points
        (N, 3) float32; normals: (N, 3) float32 finite normals.
    radius
        neighbourhood radius (m); tree: a ``cKDTree`` over ``points`` to reuse.

    Returns
    -------
    (N, 33) float32: f1, f2, f3 blocks of 11 bins, each pair adding 100/(k-1).
    """
    pts = as_xyz(points)
    nrm = as_xyz(normals, "normals")
    n = len(pts)
    if len(nrm) != n:
        raise ValueError(f"{n} points but {len(nrm)} normals")
    i, j, _ = radius_pairs(pts, radius, tree=tree) if _pairs is None else _pairs
    others = np.bincount(i, minlength=n) + np.bincount(j, minlength=n)  # k - 1
    size = n * FPFH_SIZE
    dump = size  # bin codes of skipped pairs go past the end (dropped after counting)
    counts = np.zeros(size + FPFH_SIZE, dtype=np.int64)
    pts_c, nrm_c = tuple(np.ascontiguousarray(pts.T)), tuple(np.ascontiguousarray(nrm.T))
    offsets = np.arange(3, dtype=np.int64) * N_BINS
    # Pair features in small chunks (NumPy temporaries that fit the cache: ~2x faster than large
    # ones); the bin codes "owner * 33 + bin" of each block of pairs are counted in one bincount.
    for block in range(0, len(i), _BLOCK):
        bi, bj = i[block:block + _BLOCK], j[block:block + _BLOCK]
        codes = np.empty((2, len(bi), 3), dtype=np.int64)  # forward (i owns), reverse (j owns)
        extra = []
        for start in range(0, len(bi), _CHUNK):
            sl = slice(start, start + _CHUNK)
            ci, cj = bi[sl], bj[sl]
            pi, pj = tuple(c.take(ci) for c in pts_c), tuple(c.take(cj) for c in pts_c)
            ni, nj = tuple(c.take(ci) for c in nrm_c), tuple(c.take(cj) for c in nrm_c)
            f1, f2, f3, _, valid, tie = pair_features_soa(pi, ni, pj, nj, with_ties=True,
                                                          f1_bins=(N_BINS,))
            flat = _spfh_bins(f1, f2, f3) + offsets  # (M, 3) in 0..32
            codes[0, sl] = np.where(valid, ci * FPFH_SIZE, dump)[:, None] + flat
            # The reverse pair (j, i) has the same features except where the acos values tie.
            codes[1, sl] = np.where(valid & ~tie, cj * FPFH_SIZE, dump)[:, None] + flat
            t = np.flatnonzero(tie)
            if len(t):
                r1, r2, r3, _, rvalid = pair_features_soa(
                    *(tuple(c[t] for c in vec) for vec in (pj, nj, pi, ni)), f1_bins=(N_BINS,))
                extra.append(((cj[t] * FPFH_SIZE)[rvalid, None] + _spfh_bins(r1, r2, r3)[rvalid]
                              + offsets).ravel())
        counts += np.bincount(np.concatenate([codes.ravel(), *extra]), minlength=len(counts))
    counts = counts[:size]
    counts = counts.reshape(n, FPFH_SIZE)
    table, row = _sequential_table(others, int(counts.max(initial=0)))
    return table[row[:, None], counts]


def fpfh(points: np.ndarray, normals: np.ndarray, *, radius: float = 0.03,
         tree: cKDTree | None = None) -> np.ndarray:
    """FPFH of every point, as ``pcl::FPFHEstimation`` with ``setRadiusSearch(radius)``.

    Parameters
    ----------
    points
        (N, 3) float32 finite points.
    normals
        (N, 3) float32 finite unit normals.
    radius
        neighbourhood radius (m); PCL's pipelines use twice the normal radius (0.03).
    tree
        a ``scipy.spatial.cKDTree`` over ``points`` to reuse.

    Returns
    -------
    (N, 33) float32; each 11-bin block sums to 100 (or is all zero for a point without
        neighbours at a non-zero distance).
    """
    pts = as_xyz(points)
    n = len(pts)
    if n == 0:
        return np.zeros((0, FPFH_SIZE), dtype=F32)
    pairs = radius_pairs(pts, radius, tree=tree)
    hist = spfh(pts, normals, radius=radius, _pairs=pairs).astype(np.float64)
    i, j, d2 = pairs
    keep = d2 > 0  # PCL skips the query point and duplicates (squared distance 0)
    w = (F32(1.0) / d2[keep]).astype(np.float64)  # 1.0f / dists[idx], a float
    weights = sparse.coo_matrix((w, (i[keep], j[keep])), shape=(n, n))
    out = weights @ hist + weights.T @ hist
    blocks = out.reshape(n, 3, N_BINS)
    sums = blocks.sum(axis=2, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        blocks = np.where(sums != 0, blocks * (100.0 / sums), blocks)
    return blocks.reshape(n, FPFH_SIZE).astype(F32)


def fpfh_mean(points: np.ndarray, normals: np.ndarray, *, radius: float = 0.03,
              tree: cKDTree | None = None) -> np.ndarray:
    """(33,) float32 mean of the per-point FPFH over the points whose values are all finite
    (accumulated in float64), the reference's ``fpfh_mean``."""
    values = fpfh(points, normals, radius=radius, tree=tree)
    ok = np.isfinite(values).all(axis=1)
    if not ok.any():
        return np.zeros(FPFH_SIZE, dtype=F32)
    return values[ok].astype(np.float64).mean(axis=0).astype(F32)
