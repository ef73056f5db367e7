"""FPFH + hue descriptor of the RoboCup@Home thesis: the view's shape as the first 135 bins of its VFH
(the f1, f2, f3 blocks: the extended FPFH of the view), concatenated with a saturation-weighted hue
histogram of its points.

Hue histogram (thesis): hue from RGB as in HSV, 120 bins over 360 degrees; each point votes for its hue
bin with weight S (its saturation), which keeps the histogram invariant to intensity scaling while
damping the unreliable hues of greyish points; points with V below a threshold are skipped (black is
sensor noise).

Normalisation (our choice; the thesis leaves it open): the hue block is scaled to sum to 100, like each
of the three 45-bin VFH blocks, so under the chi-square distance colour weighs as much as one of the
three shape blocks (a quarter of the descriptor's mass). A view with no coloured point gets an all-zero
hue block.
"""

from __future__ import annotations

import numpy as np

HUE_BINS = 120
SHAPE_BINS = 135  # VFH bins 0-134: f1, f2, f3
FPFH_HUE_SIZE = SHAPE_BINS + HUE_BINS  # 255


def rgb_to_hsv(colors: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 RGB -> (N, 3) float32 HSV with H in [0, 360), S and V in [0, 1] (OpenCV's float
    conversion: full hue resolution, unlike its 8-bit 0..179 hue)."""
    import cv2

    rgb = np.asarray(colors, dtype=np.uint8).reshape(-1, 1, 3).astype(np.float32) / 255.0
    if len(rgb) == 0:
        return np.zeros((0, 3), dtype=np.float32)
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV).reshape(-1, 3)


def hue_histogram(colors: np.ndarray, *, bins: int = HUE_BINS, value_threshold: float = 0.1,
                  normalize_to: float = 100.0) -> np.ndarray:
    """Saturation-weighted hue histogram of a view's points (RoboCup thesis).

    Parameters
    ----------
    colors
        (N, 3) uint8 RGB of the points.
    bins
        number of hue bins over 360 degrees (120: 3 degrees each).
    value_threshold
        points with V = max(R, G, B)/255 below it are skipped (dark = noise).
    normalize_to
        the histogram's sum (100 weighs it like one VFH block); 0 keeps raw weights.

    Returns
    -------
    (bins,) float32; all zero when no point has a non-zero weight.
    """
    hsv = rgb_to_hsv(colors)
    keep = hsv[:, 2] >= value_threshold
    hue, sat = hsv[keep, 0], hsv[keep, 1]
    idx = np.minimum((hue * (bins / 360.0)).astype(np.int64), bins - 1)
    hist = np.bincount(idx, weights=sat, minlength=bins)
    total = hist.sum()
    if normalize_to and total > 0:
        hist *= normalize_to / total
    return hist.astype(np.float32)


def fpfh_hue(vfh_308: np.ndarray, colors: np.ndarray, **hue_options) -> np.ndarray:
    """(255,) float32 FPFH+hue descriptor: VFH bins 0-134 then ``hue_histogram(colors)``.

    Parameters
    ----------
    vfh_308
        (308,) VFH of the view (``kinrec.features.vfh``; either binning).
    colors
        (N, 3) uint8 RGB of the view's points.
    hue_options
        passed to ``hue_histogram`` (``value_threshold``, ...; ``bins`` must stay 120).
    """
    v = np.asarray(vfh_308, dtype=np.float32).ravel()
    if v.size != 308:
        raise ValueError(f"expected a 308-bin VFH, got {v.size} values")
    if hue_options.get("bins", HUE_BINS) != HUE_BINS:
        raise ValueError("fpfh_hue uses 120 hue bins")
    return np.concatenate([v[:SHAPE_BINS], hue_histogram(colors, **hue_options)]).astype(np.float32)
