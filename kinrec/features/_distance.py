"""Chi-square distance between histograms, as PCL's VFH tutorial and FLANN's ``ChiSquareDistance``:
d(a, b) = sum over bins with a_i + b_i > 0 of (a_i - b_i)^2 / (a_i + b_i) -- no 1/2 factor and no
square root, so the papers' thresholds (e.g. accept below 40, reject above 200 for VFH blocks summing
to 100) apply unchanged.
"""

from __future__ import annotations

import numpy as np

BLOCK_ROWS = 256
"""Rows of a (V, D) matrix scored per pass by the row-wise scores (``chi_square_many``, and
``compare_hist_many``'s chisqr and intersection): the temporaries then stay in the CPU cache
(chi-square of 10^4 VFH views: 6 ms instead of 15 ms a query; OpenCV chi-square of 1,045 H-S
histograms: 5 ms instead of 10 ms) and memory stays bounded, with the same numbers, since each row's
score is computed from that row alone (not so for a score made by a BLAS matrix-vector product, whose
rounding depends on the rows it is given)."""


def row_blocks(n_rows: int) -> list[slice]:
    """Slices of ``BLOCK_ROWS`` rows covering ``n_rows``; a last block of one row joins the one before,
    since NumPy sums a lone row of a fancy-indexed (column-major) temporary pairwise but the rows of a
    larger one in order (``compare_hist_many``'s chisqr): the same numbers as one pass."""
    starts = list(range(0, n_rows, BLOCK_ROWS))
    if len(starts) > 1 and n_rows - starts[-1] == 1:
        starts.pop()
    return [slice(a, b) for a, b in zip(starts, [*starts[1:], n_rows])]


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
    m = np.asarray(matrix)
    if m.ndim != 2 or m.shape[1] != q.size:
        raise ValueError(f"matrix of shape {m.shape} does not match a query of {q.size} bins")
    if len(m) > BLOCK_ROWS + 1:  # in row blocks (``row_blocks``: at most BLOCK_ROWS + 1 rows each)
        return np.concatenate([chi_square_many(q, m[rows]) for rows in row_blocks(len(m))])
    m = m.astype(np.float32, copy=False)
    den = m + q
    num = m - q
    num *= num
    # Where a + b = 0 both are 0 (histograms are non-negative), so num = 0: a tiny denominator makes
    # the quotient 0 without a masked (slower) division.
    np.maximum(den, np.finfo(np.float32).tiny, out=den)
    num /= den
    return num.sum(axis=1).astype(np.float64)  # NumPy sums rows pairwise: float32 is accurate here
