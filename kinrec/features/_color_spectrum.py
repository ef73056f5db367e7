"""The colour spectrum of the 2.5D Hough pipeline (Mateo Sanguino & Ponce Gomez): hue, saturation
and intensity histograms of the object's pixels, and their normalised correlation w_CS.

The paper describes the object's colour by its hue-saturation-intensity (HSI) distribution and
compares two by normalised correlation. kinrec's spectrum is the three 1-D histograms concatenated,
each normalised to sum 1 (so hue, saturation and intensity weigh alike):

- hue: ``hue_bins`` bins over 0-360 degrees, each pixel weighted by its saturation, as the RoboCup
  thesis' hue histogram (``kinrec.features.fpfh_hue``) does: the hue of a greyish pixel is noise;
- saturation S = 1 - 3 min(R, G, B) / (R + G + B) (HSI's, not HSV's), ``sat_bins`` bins over [0, 1];
- intensity I = (R + G + B) / 3, ``int_bins`` bins over [0, 255].

The hue is HSV's hexagonal hue (OpenCV's 8-bit ``COLOR_RGB2HSV``, 2-degree steps), which HSI's
arccos formula approximates to within a few degrees.
"""

from __future__ import annotations

import numpy as np

HUE_BINS = 36  # 10 degrees each
SAT_BINS = 16
INT_BINS = 16


def color_spectrum(colors: np.ndarray, *, hue_bins: int = HUE_BINS, sat_bins: int = SAT_BINS,
                   int_bins: int = INT_BINS) -> np.ndarray:
    """Hue-saturation-intensity spectrum of an object's pixels (or points).

    Args:
        colors: (N, 3) uint8 RGB of the masked pixels (``image[mask]``) or of a view's points.
        hue_bins, sat_bins, int_bins: bins of each part.

    Returns:
        (hue_bins + sat_bins + int_bins,) float32: [hue | saturation | intensity], each part summing
        to 1 (a part with no weight, e.g. the hue of an all-grey object, stays all zero).
    """
    import cv2

    rgb = np.asarray(colors, dtype=np.uint8).reshape(-1, 3)
    out = np.zeros(hue_bins + sat_bins + int_bins, np.float64)
    if len(rgb) == 0:
        return out.astype(np.float32)
    # OpenCV's 8-bit hue (2-degree steps, 0..179): 4x faster than the float conversion and exact
    # for any bin width that is a multiple of 2 degrees.
    hue = cv2.cvtColor(np.ascontiguousarray(rgb).reshape(-1, 1, 3), cv2.COLOR_RGB2HSV)[:, 0, 0] * 2.0
    r, g, b = (rgb[:, i].astype(np.float32) for i in range(3))  # columns: 5x faster than axis=1 reductions
    total = r + g + b
    sat = np.divide(3.0 * np.minimum(np.minimum(r, g), b), total, out=np.ones_like(total), where=total > 0)
    sat = 1.0 - sat
    intensity = total / 3.0
    parts = [
        np.bincount(np.minimum((hue * (hue_bins / 360.0)).astype(np.int64), hue_bins - 1),
                    weights=sat, minlength=hue_bins),
        np.bincount(np.minimum((sat * sat_bins).astype(np.int64), sat_bins - 1), minlength=sat_bins),
        np.bincount(np.minimum((intensity * (int_bins / 256.0)).astype(np.int64), int_bins - 1),
                    minlength=int_bins),
    ]
    start = 0
    for part in parts:
        s = part.sum()
        out[start:start + len(part)] = part / s if s > 0 else 0.0
        start += len(part)
    return out.astype(np.float32)


def color_fitness(scene: np.ndarray, references: np.ndarray) -> np.ndarray:
    """w_CS: normalised (Pearson) correlation of a scene colour spectrum with each reference's.

    The same number as ``cv2.compareHist(..., HISTCMP_CORREL)`` of the two spectra (1 when a
    spectrum is constant, as OpenCV).

    Args:
        scene: (D,) float spectrum; references: (D,) or (V, D).

    Returns:
        (V,) float64 in [-1, 1], or a 0-d array for one reference.
    """
    from kinrec.features._color_hist import compare_hist_many

    return compare_hist_many(scene, references, "correlation")
