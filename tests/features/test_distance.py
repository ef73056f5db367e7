"""Chi-square distance (PCL's VFH tutorial / FLANN form)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from kinrec.features import chi_square, chi_square_many

hist = arrays(np.float32, 40, elements=st.floats(0, 100, width=32))


def test_chi_square_formula():
    a = np.array([1.0, 0.0, 3.0, 0.0])
    b = np.array([3.0, 2.0, 3.0, 0.0])
    # (1-3)^2/4 + (0-2)^2/2 + 0 + (skipped 0/0) = 1 + 2
    assert chi_square(a, b) == pytest.approx(3.0)
    assert chi_square(a, a) == 0.0
    with pytest.raises(ValueError):
        chi_square(a, b[:3])


@settings(max_examples=50, deadline=None, derandomize=True)
@given(a=hist, b=hist)
def test_chi_square_symmetric_nonnegative(a, b):
    d = chi_square(a, b)
    assert d >= 0 and d == pytest.approx(chi_square(b, a))
    assert chi_square(a, b) <= float(np.sum(a) + np.sum(b)) + 1e-3  # (a-b)^2/(a+b) <= a+b


def test_chi_square_many_matches_pairwise(ref_views):
    from kinrec.features import vfh

    descs = np.stack([vfh(*v.normal_set("file_normals")) for v in ref_views[:40]])
    q = len(descs) // 2
    d = chi_square_many(descs[q], descs)
    assert d.shape == (len(descs),) and d.dtype == np.float64 and d[q] == 0.0
    assert (np.delete(d, q) > 0).all()  # distinct views
    expect = np.array([chi_square(descs[q], row) for row in descs])
    np.testing.assert_allclose(d, expect, rtol=1e-5, atol=1e-4)
    with pytest.raises(ValueError):
        chi_square_many(descs[q][:-1], descs)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(q=hist, m=arrays(np.float32, (7, 40), elements=st.floats(0, 100, width=32)))
def test_chi_square_many_property(q, m):
    np.testing.assert_allclose(chi_square_many(q, m), [chi_square(q, r) for r in m], rtol=1e-4, atol=1e-3)



def test_row_blocks_cover_every_row_and_leave_no_lone_last_row():
    from kinrec.features._distance import BLOCK_ROWS, row_blocks

    for n in (0, 1, BLOCK_ROWS, BLOCK_ROWS + 1, BLOCK_ROWS + 2, 3 * BLOCK_ROWS + 1, 1000):
        blocks = row_blocks(n)
        assert np.array_equal(np.concatenate([np.arange(n)[b] for b in blocks] or [np.arange(0)]), np.arange(n))
        assert all(b.stop - b.start >= 2 for b in blocks[1:])
        assert all(b.stop - b.start <= BLOCK_ROWS + 1 for b in blocks)


@settings(max_examples=25, deadline=None)
@given(rows=st.integers(1, 900), seed=st.integers(0, 2**16))
@example(rows=513, seed=1)
def test_chi_square_many_in_row_blocks_is_one_pass(rows: int, seed: int) -> None:
    """Above ``BLOCK_ROWS`` rows the scan runs in blocks: the same numbers as one pass over the matrix."""
    import kinrec.features._distance as distance

    rng = np.random.default_rng(seed)
    m = (rng.random((rows, 308)) ** 3 * 10).astype(np.float32)
    m[:, rng.random(308) < 0.2] = 0  # empty bins, as real histograms have
    q = m[rng.integers(rows)]
    blocked = chi_square_many(q, m)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(distance, "BLOCK_ROWS", 10**9)
        assert np.array_equal(blocked, chi_square_many(q, m))
