"""Hue-saturation colour histograms of views, via OpenCV (``cv2.calcHist`` / ``cv2.compareHist``).

The 2-D H-S histogram is OpenCV's classic colour model for object histograms (hue and saturation,
brightness ignored): 30 hue bins over OpenCV's 8-bit hue range 0..179 (6 degrees each) by 32
saturation bins over 0..255. ``kinrec.db`` stores it flattened (30 * 32 floats, key ``hs_hist``).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

H_BINS = 30
S_BINS = 32

CompareMethod = Literal["correlation", "bhattacharyya", "chisqr", "intersection"]


def hs_histogram(colors: np.ndarray, *, h_bins: int = H_BINS, s_bins: int = S_BINS,
                 value_threshold: int = 0) -> np.ndarray:
    """Normalised 2-D hue-saturation histogram of a view's points.

    Parameters
    ----------
    colors
        (N, 3) uint8 RGB.
    h_bins, s_bins
        bins over hue 0..179 (OpenCV's 8-bit HSV) and saturation 0..255.
    value_threshold
        points with V (0..255) below it are left out (dark pixels have no colour).

    Returns
    -------
    (h_bins, s_bins) float32 summing to 1 (all zero when no point is counted).
    """
    import cv2

    rgb = np.ascontiguousarray(np.asarray(colors, dtype=np.uint8).reshape(-1, 1, 3))
    if len(rgb) == 0:
        return np.zeros((h_bins, s_bins), dtype=np.float32)
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    mask = None
    if value_threshold > 0:
        mask = (hsv[..., 2] >= value_threshold).astype(np.uint8)
    hist = cv2.calcHist([hsv], [0, 1], mask, [h_bins, s_bins], [0, 180, 0, 256])
    total = float(hist.sum())
    if total > 0:
        hist /= total
    return hist.astype(np.float32)


_METHODS = {
    "correlation": 0,     # cv2.HISTCMP_CORREL: 1 = identical
    "chisqr": 1,          # cv2.HISTCMP_CHISQR: sum (a-b)^2 / a (OpenCV's asymmetric form), 0 = identical
    "intersection": 2,    # cv2.HISTCMP_INTERSECT: sum min(a, b), 1 = identical for normalised histograms
    "bhattacharyya": 3,   # cv2.HISTCMP_BHATTACHARYYA: 0 = identical, 1 = disjoint
}


def compare_hs(a: np.ndarray, b: np.ndarray, method: CompareMethod = "correlation") -> float:
    """Compare two H-S histograms with ``cv2.compareHist``.

    a, b: (h_bins, s_bins) or flattened histograms of the same size (``hs_histogram``). Returns the
    OpenCV score: similarity for "correlation" and "intersection", distance for "bhattacharyya" and
    "chisqr".
    """
    import cv2

    if method not in _METHODS:
        raise ValueError(f"method must be one of {sorted(_METHODS)}, not {method!r}")
    ha = np.ascontiguousarray(a, dtype=np.float32).ravel()
    hb = np.ascontiguousarray(b, dtype=np.float32).ravel()
    if ha.size != hb.size:
        raise ValueError(f"histograms of different sizes: {ha.size} and {hb.size}")
    return float(cv2.compareHist(ha, hb, _METHODS[method]))


def interior_mask(mask: np.ndarray, erode_px: int) -> np.ndarray:
    """The pixels of ``mask`` at least ``erode_px`` pixels inside its border (``cv2.erode`` with a
    (2 erode_px + 1)-square ellipse): a Kinect's depth-to-colour registration is off by a few pixels
    at object edges, so border pixels may carry the table's or the background's colour.

    mask: (H, W) bool. Returns (H, W) bool, a subset of ``mask``; ``mask`` itself when ``erode_px``
    <= 0 or when erosion would leave no pixel (a thin object keeps its colours).
    (Measured on mosd/learn, ``bench/bench_hough2d.py``: erosion did not help naming, so the
    pipelines do not erode.)
    """
    import cv2

    mask = np.asarray(mask, dtype=bool)
    if erode_px <= 0 or not mask.any():
        return mask
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * erode_px + 1, 2 * erode_px + 1))
    inner = cv2.erode(mask.astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    return inner if inner.any() else mask


def half_plane_cuts(pixels: np.ndarray, n_cuts: int, keep: tuple[float, float] = (0.5, 0.9),
                    seed: int = 0) -> np.ndarray:
    """Partly hidden copies of one view: each keeps the pixels on one side of a straight line, as an
    object standing behind another shows only part of itself.

    Parameters
    ----------
    pixels
        (N, 2) float image positions (u, v) of the view's points (any planar coordinates, e.g.
        x / z, y / z of camera-frame points).
    n_cuts
        number of copies.
    keep
        (low, high): each copy keeps a fraction f drawn uniformly from [low, high] of the points,
        the ceil(f N) with the smallest projections on a direction drawn uniformly over the circle
        (a rank cut: exactly that many whatever the object's shape or ties).
    seed
        ``numpy.random.default_rng`` seed: the same seed gives the same cuts.

    Returns
    -------
    (n_cuts, N) bool, row k the points copy k keeps (at least one when N > 0).
    """
    low, high = (float(x) for x in keep)
    if not 0.0 < low <= high <= 1.0:
        raise ValueError(f"keep must be 0 < low <= high <= 1, not {keep!r}")
    uv = np.asarray(pixels, np.float64).reshape(-1, 2)
    rng = np.random.default_rng(seed)
    angles = rng.uniform(0.0, 2.0 * np.pi, n_cuts)
    fractions = rng.uniform(low, high, n_cuts)
    out = np.zeros((n_cuts, len(uv)), bool)
    if len(uv) == 0:
        return out
    proj = uv @ np.stack([np.cos(angles), np.sin(angles)])  # (N, n_cuts)
    # the k-th smallest projections, k = ceil(f N): a rank cut keeps exactly that many even on ties
    order = np.argsort(proj, axis=0, kind="stable")
    counts = np.maximum(np.ceil(fractions * len(uv)).astype(np.int64), 1)
    for k in range(n_cuts):
        out[k, order[:counts[k], k]] = True
    return out
