"""Chi-square distance between histograms, as PCL's VFH tutorial and FLANN's ``ChiSquareDistance``:
d(a, b) = sum over bins with a_i + b_i > 0 of (a_i - b_i)^2 / (a_i + b_i) -- no 1/2 factor and no
square root, so the papers' thresholds (e.g. accept below 40, reject above 200 for VFH blocks summing
to 100) apply unchanged.
"""

from __future__ import annotations

import numpy as np


def chi_square(a: np.ndarray, b: np.ndarray) -> float:
    """Chi-square distance of two (D,) histograms (non-negative); bins where a + b = 0 are skipped."""
    a = np.asarray(a, dtype=np.float64).ravel()
    b = np.asarray(b, dtype=np.float64).ravel()
    if a.shape != b.shape:
        raise ValueError(f"histograms of different lengths: {a.size} and {b.size}")
    den = a + b
    num = (a - b) ** 2
    return float(np.divide(num, den, out=np.zeros_like(num), where=den > 0).sum())


def chi_square_many(query: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """Chi-square distances from one (D,) histogram to each row of a (V, D) matrix.

    Computed in float32 (the descriptors' type); returns (V,) float64.
    Histograms must be non-negative (a bin where both are 0 contributes 0).
    A linear scan like FLANN's linear index, i.e. exact k-NN after an ``argsort``/``argpartition``.
    """
    q = np.asarray(query, dtype=np.float32).ravel()
    m = np.asarray(matrix, dtype=np.float32)
    if m.ndim != 2 or m.shape[1] != q.size:
        raise ValueError(f"matrix of shape {m.shape} does not match a query of {q.size} bins")
    den = m + q
    num = m - q
    num *= num
    # Where a + b = 0 both are 0 (histograms are non-negative), so num = 0: a tiny denominator makes
    # the quotient 0 without a masked (slower) division.
    np.maximum(den, np.finfo(np.float32).tiny, out=den)
    num /= den
    return num.sum(axis=1).astype(np.float64)  # NumPy sums rows pairwise: float32 is accurate here
