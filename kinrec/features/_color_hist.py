"""Colour-histogram matching of the 2D image pipeline (Neves et al.): one query histogram against every
database view at once, with ``cv2.compareHist``'s four classic comparisons.

The histogram itself is kinrec's H-S histogram (``kinrec.features.hs_histogram``, database key
``hs_hist``: 30 hue x 32 saturation bins, OpenCV's ``calcHist`` over 8-bit HSV, normalised to sum 1)
of the object's masked ROI pixels, ``hs_histogram(image[mask])`` - the same numbers as ``calcHist``
with the mask, so no second histogram is needed. What ``cv2.compareHist`` lacks is a batch form: it
compares two histograms per call (about 5 us each from Python); ``compare_hist_many`` computes the
same formulas for a (V, D) matrix in one numpy pass, number for number (double accumulation, as
OpenCV).
"""

from __future__ import annotations

import numpy as np

from kinrec.features._color import CompareMethod
from kinrec.features._distance import BLOCK_ROWS, row_blocks

#: True where a larger score means more alike (OpenCV's correlation and intersection).
HIGHER_IS_BETTER: dict[str, bool] = {"correlation": True, "chisqr": False, "intersection": True,
                                     "bhattacharyya": False}
_DBL_EPSILON = np.finfo(np.float64).eps
_FLT_EPSILON = float(np.finfo(np.float32).eps)


def compare_hist_many(query: np.ndarray, stored: np.ndarray,
                      method: CompareMethod = "correlation") -> np.ndarray:
    """``cv2.compareHist(query, stored[v], method)`` for every stored histogram v, vectorised.

    OpenCV's formulas (``modules/imgproc/src/histogram.cpp``), with q = query, h = stored[v]:

    - correlation: sum (q - q_mean)(h - h_mean) / sqrt(sum (q - q_mean)^2 sum (h - h_mean)^2),
      1 when the denominator is 0;
    - chisqr: sum over bins with q != 0 of (q - h)^2 / q (OpenCV's asymmetric form: the query is
      the first argument);
    - intersection: sum min(q, h);
    - bhattacharyya: sqrt(max(0, 1 - sum sqrt(q h) / sqrt(sum q sum h))).

    Args:
        query: (D,) or any shape of D float32 histogram bins (e.g. (30, 32)).
        stored: (V, D) float32 (or the same values as float64) matrix of database histograms, or one
            (D,) histogram.
        method: "correlation", "chisqr", "intersection" or "bhattacharyya".

    Returns:
        (V,) float64 scores (a 0-d array for one stored histogram). Similarities for correlation and
        intersection, distances for chisqr and bhattacharyya (``HIGHER_IS_BETTER``).
    """
    if method not in HIGHER_IS_BETTER:
        raise ValueError(f"method must be one of {sorted(HIGHER_IS_BETTER)}, not {method!r}")
    # OpenCV accumulates float32 bins in double; a float64 ``stored`` (converted once by the
    # caller, e.g. at database load) skips the conversion here.
    q = np.asarray(query, dtype=np.float64).ravel()
    h = np.asarray(stored)
    single = h.ndim == 1
    h = h.reshape(1, -1) if single else h.reshape(len(h), -1)
    if h.shape[1] != q.size:
        raise ValueError(f"histograms of different sizes: {q.size} and {h.shape[1]}")
    if method in ("chisqr", "intersection") and len(h) > BLOCK_ROWS + 1:
        # Row by row without BLAS: in row blocks (``row_blocks``), the same numbers, faster.
        return np.concatenate([compare_hist_many(q, h[rows], method) for rows in row_blocks(len(h))])
    h = h if h.dtype == np.float64 else h.astype(np.float64)
    if method == "correlation":
        n = q.size
        s1, s11 = q.sum(), (q * q).sum()
        s2, s22, s12 = h.sum(axis=1), (h * h).sum(axis=1), h @ q
        num = s12 - s1 * s2 / n
        den2 = (s11 - s1 * s1 / n) * (s22 - s2 * s2 / n)
        ok = np.abs(den2) > _DBL_EPSILON
        out = np.divide(num, np.sqrt(np.abs(den2)), out=np.ones_like(num), where=ok)
    elif method == "chisqr":
        nz = np.abs(q) > _DBL_EPSILON
        out = ((q[nz] - h[:, nz]) ** 2 / q[nz]).sum(axis=1)
    elif method == "intersection":
        out = np.minimum(q, h).sum(axis=1)
    else:
        prod = q.sum() * h.sum(axis=1)
        scale = np.divide(1.0, np.sqrt(np.abs(prod)), out=np.ones_like(prod), where=np.abs(prod) > _FLT_EPSILON)
        # sqrt(q h) = sqrt(q) sqrt(h): a matrix product, 5x faster than the elementwise form.
        out = np.sqrt(np.maximum(1.0 - (np.sqrt(h) @ np.sqrt(q)) * scale, 0.0))
    return out[0] if single else out


def best_match(query: np.ndarray, stored: np.ndarray, method: CompareMethod = "correlation") -> tuple[int, float]:
    """Index and score of the stored histogram most like ``query`` by ``method``.

    query: (D,) histogram; stored: (V, D), V >= 1. Returns (index, score).
    """
    scores = compare_hist_many(query, stored, method)
    i = int(np.argmax(scores) if HIGHER_IS_BETTER[method] else np.argmin(scores))
    return i, float(scores[i])
