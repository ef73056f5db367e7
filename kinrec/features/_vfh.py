"""Viewpoint Feature Histogram (Rusu et al., "Fast 3D Recognition and Pose Using the Viewpoint Feature
Histogram", IROS 2010), as ``pcl::VFHEstimation`` in PCL 1.13, bin for bin.

Layout of the (308,) float32 result: bins 0-44 f1 (angle), 45-89 f2, 90-134 f3 (cosines), 135-179 f4
(size component, zero unless asked for), 180-307 the viewpoint component. Each block of the
extended-FPFH part sums to 100 (N-1 pairs of 100/(N-1)), the viewpoint block to 100 (N points of 100/N).

Two binnings (see the PCL reference README, section 3):

- ``binning="paper"``: as the VFH paper and PCL <= 1.10.0: f2, f3 binned linearly over [-1, 1], the
  viewpoint angle from the unit 3-D view direction.
- ``binning="pcl"``: PCL >= 1.10.1: f2 and f3 binned like the angle f1 (only bins 15..29 of their
  blocks can be hit), the view direction normalised as the 4-vector ``(vp - c, -1)``.

The arithmetic follows PCL's float32 order (centroid sums in point order, per-bin sequential float
additions, bin indices computed in double), so the result equals PCL's up to a rare value on a bin edge.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from kinrec.features._pair import F32, as_xyz, dot3, pair_features_soa, sequential_sum, sequential_sums

N_BINS_F = 45
N_BINS_VP = 128
VFH_SIZE = 4 * N_BINS_F + N_BINS_VP  # 308
# PCL's d_pi_ = 1.0f / (2.0f * float(M_PI)), a float, promoted to double in the bin formula.
_D_PI = float(F32(1.0) / (F32(2.0) * F32(np.pi)))

Binning = Literal["paper", "pcl"]


def centroid_f32(points: np.ndarray) -> np.ndarray:
    """(3,) float32 mean of (N, 3) float32 points as ``pcl::compute3DCentroid``: float sums in point
    order, then divided by N."""
    pts = np.asarray(points, dtype=F32)
    return (sequential_sum(pts) / F32(len(pts))).astype(F32)


def _angle_bins(f: np.ndarray, nbins: int) -> np.ndarray:
    """PCL: floor(nbins * ((f + M_PI) * d_pi_)) in double."""
    return np.floor(nbins * ((f.astype(np.float64) + np.pi) * _D_PI)).astype(np.int64)


def _cosine_bins(f: np.ndarray, nbins: int) -> np.ndarray:
    """Paper / PCL <= 1.10.0: floor(nbins * ((f + 1.0) * 0.5)) in double."""
    return np.floor(nbins * ((f.astype(np.float64) + 1.0) * 0.5)).astype(np.int64)


def _histogram(bins: np.ndarray, nbins: int, table: np.ndarray) -> np.ndarray:
    counts = np.bincount(np.clip(bins, 0, nbins - 1), minlength=nbins)
    return table[counts]


def vfh(points: np.ndarray, normals: np.ndarray, *,
        viewpoint: tuple[float, float, float] | np.ndarray = (0.0, 0.0, 0.0),
        binning: Binning = "paper", size_component: bool = False,
        centroid: np.ndarray | None = None) -> np.ndarray:
    """VFH of one view (``pcl::VFHEstimation``, normalised bins, no distance normalisation).

    Parameters
    ----------
    points
        (N, 3) float32 finite points of the view.
    normals
        (N, 3) float32 finite unit normals (oriented towards the viewpoint).
    viewpoint
        (3,) sensor position, in the points' frame.
    binning
        "paper" (VFH paper) or "pcl" (PCL >= 1.10.1); see the module docstring.
    size_component
        fill bins 135-179 with the pair distances (PCL's ``setFillSizeComponent``:
        bin = round(100 * |p - c|), in metres * 100, clamped to 0..44).
    centroid
        (3,) centroid to use instead of the points' mean (``setCentroidToUse``).

    Returns
    -------
    (308,) float32 histogram.
    """
    if binning not in ("paper", "pcl"):
        raise ValueError(f"binning must be 'paper' or 'pcl', not {binning!r}")
    pts = as_xyz(points)
    nrm = as_xyz(normals, "normals")
    if len(pts) != len(nrm):
        raise ValueError(f"{len(pts)} points but {len(nrm)} normals")
    out = np.zeros(VFH_SIZE, dtype=F32)
    n = len(pts)
    if n == 0:
        return out
    c = centroid_f32(pts) if centroid is None else np.asarray(centroid, dtype=F32).reshape(3)
    n_mean = (sequential_sum(nrm) / F32(n)).astype(F32)  # not renormalised, as PCL

    cols = lambda a: tuple(np.ascontiguousarray(a.T))  # noqa: E731
    f1, f2, f3, f4, valid = pair_features_soa(tuple(c), tuple(n_mean), cols(pts), cols(nrm),
                                                   f1_bins=(N_BINS_F,))
    f1, f2, f3, f4 = f1[valid], f2[valid], f3[valid], f4[valid]
    # 100/(N-1) per pair (PCL counts the centroid as the Nth point); N = 1 divides by zero in PCL too.
    with np.errstate(divide="ignore"):
        incr = F32(100.0) / F32(n - 1)
    table = sequential_sums(incr, int(valid.sum()))
    out[0:45] = _histogram(_angle_bins(f1, N_BINS_F), N_BINS_F, table)
    bins_cos = _angle_bins if binning == "pcl" else _cosine_bins
    out[45:90] = _histogram(bins_cos(f2, N_BINS_F), N_BINS_F, table)
    out[90:135] = _histogram(bins_cos(f3, N_BINS_F), N_BINS_F, table)
    if size_component:
        # pcl_round = floor(x + 0.5) in double
        out[135:180] = _histogram(np.floor(f4.astype(np.float64) * 100 + 0.5).astype(np.int64),
                                  N_BINS_F, table)

    vp = np.asarray(viewpoint, dtype=F32).reshape(3)
    d = (vp - c).astype(F32)
    if binning == "pcl":
        # (vp, 0) - (c, 1): the 4-vector with a -1 4th component, normalised in 4-D.
        sq = (d[0] * d[0] + d[2] * d[2]) + (d[1] * d[1] + F32(1.0))
    else:
        sq = (d[0] * d[0] + d[2] * d[2]) + d[1] * d[1]
    if sq > 0:
        d = (d / np.sqrt(sq)).astype(F32)
    alpha = (dot3(nrm, d[None]).astype(np.float64) + 1.0) * 0.5
    vp_bins = np.floor(alpha * N_BINS_VP).astype(np.int64)
    vp_table = sequential_sums(F32(100.0 / n), n)
    out[180:] = _histogram(vp_bins, N_BINS_VP, vp_table)
    return out
