"""PCL's ``computePairFeatures`` (pcl/features/src/pfh.cpp) vectorised, in PCL's float32 arithmetic.

PCL works on ``Eigen::Vector4f`` with a zero 4th component; compiled with SSE (no FMA), Eigen reduces a
4-float dot product as ``(a0*b0 + a2*b2) + (a1*b1 + a3*b3)``. These helpers reproduce that order so the
features, and hence the bins they fall into, match PCL's bit for bit. Vectors are handled as tuples of
three (M,) component arrays (structure of arrays): much faster in NumPy than (M, 3) rows.
"""

from __future__ import annotations

import ctypes
import ctypes.util

import numpy as np

F32 = np.float32

Vec = tuple[np.ndarray, np.ndarray, np.ndarray]


def as_xyz(array: np.ndarray, name: str = "points", dtype: type = F32) -> np.ndarray:
    """``array`` as a C-contiguous (N, 3) array of ``dtype``; ValueError for any other shape."""
    a = np.ascontiguousarray(array, dtype=dtype)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must be an (N, 3) array, not {a.shape}")
    return a


def dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product of (..., 3) float32 arrays in Eigen's SSE ``Vector4f`` reduction order."""
    return (a[..., 0] * b[..., 0] + a[..., 2] * b[..., 2]) + a[..., 1] * b[..., 1]


def _dot(a: Vec, b: Vec) -> np.ndarray:
    """``dot3`` on component tuples."""
    return (a[0] * b[0] + a[2] * b[2]) + a[1] * b[1]


def _cross(a: Vec, b: Vec) -> Vec:
    """Eigen ``cross3``: products then differences, no FMA."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _load_libm() -> ctypes.CDLL | None:
    try:
        libm = ctypes.CDLL(ctypes.util.find_library("m") or "libm.so.6")
        libm.acosf.restype = ctypes.c_float
        libm.acosf.argtypes = [ctypes.c_float]
        libm.atan2f.restype = ctypes.c_float
        libm.atan2f.argtypes = [ctypes.c_float, ctypes.c_float]
        return libm
    except (OSError, AttributeError):
        return None


# PCL calls the C library's float acosf / atan2f. NumPy's float32 loops are its own (SIMD) code and
# differ from glibc's in about a third of the cases, glibc from the correctly rounded value in 5-15%;
# an ulp matters only where it flips a comparison or a bin, so values are computed correctly
# rounded (via double) and only those few critical ones are recomputed with the C library's function.
_LIBM = _load_libm()


def _acos_greater(x1: np.ndarray, x2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``acosf(x1) > acosf(x2)`` and ``acosf(x1) == acosf(x2)`` for |cosines| x1, x2 in [0, 1].

    acos is decreasing with slope <= -1 and its float results are below 2 (ulp <= 1.2e-7), so
    where |x1 - x2| > 4e-7 the order is that of -x: no acos is evaluated. Only the few closer pairs
    get the C library's ``acosf`` (PCL's values), which decides the order and the ties. A value
    above 1 (a not-quite-unit normal) has a NaN acos, and every comparison with NaN is false.
    """
    greater = (x1 < x2) & (x2 <= 1)
    tie = np.zeros(np.shape(greater), dtype=bool)
    close = np.flatnonzero(np.abs(x1 - x2) <= F32(4e-7))
    if len(close):
        xa, xb = np.broadcast_to(x1, greater.shape)[close], np.broadcast_to(x2, greater.shape)[close]
        if _LIBM is not None:
            aa = np.array([_LIBM.acosf(float(v)) for v in xa], dtype=F32)
            ab = np.array([_LIBM.acosf(float(v)) for v in xb], dtype=F32)
        else:
            aa = np.arccos(xa.astype(np.float64)).astype(F32)
            ab = np.arccos(xb.astype(np.float64)).astype(F32)
        greater[close] = aa > ab
        tie[close] = aa == ab
    return greater, tie


def _atan2_f32(y: np.ndarray, x: np.ndarray, edge_bins: tuple[int, ...] = ()) -> np.ndarray:
    """float32 atan2, correctly rounded (via double); where the angle lies within a few ulps of a
    bin edge of ``floor(nbins * (f + pi) / (2 pi))`` for one of ``edge_bins``, the C library's
    ``atan2f`` value (PCL's) instead."""
    f = np.arctan2(y.astype(np.float64), x.astype(np.float64)).astype(F32)
    if _LIBM is not None and edge_bins:
        near = np.zeros(f.shape, dtype=bool)
        for nbins in edge_bins:
            t = nbins * ((f.astype(np.float64) + np.pi) / (2 * np.pi))
            near |= np.abs(t - np.round(t)) < nbins * 4e-7  # 4e-7 rad > 2 ulps of |f| <= pi
        for k in np.flatnonzero(near):
            f[k] = _LIBM.atan2f(float(y[k]), float(x[k]))
    return f


def _columns(a: np.ndarray) -> Vec:
    a = np.asarray(a, dtype=F32)
    return (a[..., 0], a[..., 1], a[..., 2])


def pair_features_soa(p1: Vec, n1: Vec, p2: Vec, n2: Vec, *, with_ties: bool = False,
                      f1_bins: tuple[int, ...] = ()) -> tuple[np.ndarray, ...]:
    """``pair_features`` on component tuples (each a float32 array or a float32 scalar).

    ``f1_bins``: the bin counts f1 will be binned with (45 for VFH, 11 for FPFH), so that f1 is
    PCL's value to the ulp where that decides the bin.
    """
    d = (p2[0] - p1[0], p2[1] - p1[1], p2[2] - p1[2])
    f4 = np.sqrt(_dot(d, d))
    with np.errstate(divide="ignore", invalid="ignore"):
        a1 = _dot(n1, d) / f4
        a2 = _dot(n2, d) / f4
        # PCL compares acos(|a|) in float, so ties after rounding keep the first ordering.
        swap, tie = _acos_greater(np.abs(a1), np.abs(a2))
        u = tuple(np.where(swap, b, a) for a, b in zip(n1, n2))
        m = tuple(np.where(swap, a, b) for a, b in zip(n1, n2))
        d = tuple(np.where(swap, -c, c) for c in d)
        f3 = np.where(swap, -a2, a1)
        v = _cross(d, u)
        v_norm = np.sqrt(_dot(v, v))
        v = (v[0] / v_norm, v[1] / v_norm, v[2] / v_norm)
        w = _cross(u, v)
        f2 = _dot(v, m)
        f1 = _atan2_f32(_dot(w, m), _dot(u, m), f1_bins)
    valid = (f4 != 0) & (v_norm != 0)
    if with_ties:
        return f1, f2, f3, f4, valid, tie
    return f1, f2, f3, f4, valid


def pair_features(p1: np.ndarray, n1: np.ndarray, p2: np.ndarray, n2: np.ndarray, *,
                  with_ties: bool = False, f1_bins: tuple[int, ...] = ()) -> tuple[np.ndarray, ...]:
    """Point-pair features of Rusu et al. (PFH/FPFH/VFH), as ``pcl::computePairFeatures``.

    p1, n1, p2, n2: (M, 3) float32 (or broadcastable, e.g. (1, 3) for a centroid). Returns
    ``(f1, f2, f3, f4, valid)``: four (M,) float32 arrays and an (M,) bool mask; PCL skips a pair
    (returns false) when the distance f4 is 0 or the Darboux ``v = d x u`` is the zero vector.
    f1 = atan2(w.n2, u.n2) in [-pi, pi]; f2 = v.n2 and f3 = u.d/|d| in [-1, 1]; f4 = |p2 - p1|.

    With ``with_ties``, a sixth (M,) bool array marks the pairs where the two acos values are equal
    in float: only for those does swapping the two points change the features (FPFH needs both
    directions of a pair, and computes the reverse one only where it differs). ``f1_bins``: see
    ``pair_features_soa``.
    """
    shape = np.broadcast_shapes(np.shape(p1), np.shape(n1), np.shape(p2), np.shape(n2))[:-1]
    out = pair_features_soa(_columns(p1), _columns(n1), _columns(p2), _columns(n2), with_ties=with_ties,
                            f1_bins=f1_bins)
    return tuple(np.broadcast_to(o, shape) for o in out)


def sequential_sums(increment: float, max_count: int) -> np.ndarray:
    """Value of a float32 bin after k additions of ``increment`` (k = 0..max_count), as PCL's loop.

    PCL adds one float increment at a time to each bin; with a constant increment the result depends
    only on the count, so a table of sequential float32 sums reproduces it exactly (``np.cumsum`` on
    float32 accumulates sequentially, unlike ``np.sum``'s pairwise summation).
    """
    table = np.zeros(max_count + 1, dtype=F32)
    if max_count > 0:
        table[1:] = np.cumsum(np.full(max_count, increment, dtype=F32), dtype=F32)
    return table


def sequential_sum(values: np.ndarray) -> np.ndarray:
    """Column sums of an (N, D) float32 array accumulated row by row in float32 (PCL's loops)."""
    values = np.asarray(values, dtype=F32)
    if len(values) == 0:
        return np.zeros(values.shape[1:], dtype=F32)
    return np.cumsum(values, axis=0, dtype=F32)[-1]
