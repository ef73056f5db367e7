"""Batched cv2.compareHist of H-S histograms (Neves et al.'s colour-histogram matching)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from image_views import milk_view

from kinrec.features import HIGHER_IS_BETTER, best_match, compare_hist_many
from kinrec.features._color import _METHODS, hs_histogram


def _real_histograms() -> np.ndarray:
    """H-S histograms of real pixels: the milk carton and 11 windows of the scene around it."""
    view = milk_view()
    hists = [hs_histogram(view.rgb[view.mask])]
    for v in range(0, 440, 40):
        hists.append(hs_histogram(view.rgb[v:v + 40, 100:400].reshape(-1, 3)))
    return np.stack([h.ravel() for h in hists])


@pytest.mark.parametrize("method", sorted(_METHODS))
def test_equals_cv2_compare_hist_number_for_number(method):
    import cv2

    stored = _real_histograms()
    for query in stored[:4]:
        got = compare_hist_many(query, stored, method)
        want = np.array([cv2.compareHist(query, h, _METHODS[method]) for h in stored])
        assert got.shape == (len(stored),) and got.dtype == np.float64
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-13)
    # float64 stored values (converted once at database load) give the same numbers
    np.testing.assert_allclose(compare_hist_many(stored[0], stored.astype(np.float64), method),
                               compare_hist_many(stored[0], stored, method), rtol=0, atol=0)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31), method=st.sampled_from(sorted(_METHODS)), zeros=st.floats(0, 0.9))
def test_equals_cv2_on_sparse_random_histograms(seed, method, zeros):
    import cv2

    rng = np.random.default_rng(seed)
    stored = rng.random((5, 64)).astype(np.float32)
    stored[rng.random(stored.shape) < zeros] = 0  # empty bins: chi-square skips them, as OpenCV
    query = stored[0] * rng.uniform(0.5, 2.0)
    want = np.array([cv2.compareHist(query, h, _METHODS[method]) for h in stored])
    got = compare_hist_many(query, stored, method)
    if method == "bhattacharyya":
        # sqrt(1 - BC) turns a 1e-16 rounding difference of BC ~ 1 (identical shapes) into 1e-8:
        # compare 1 - BC itself.
        got, want = got ** 2, want ** 2
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


def test_best_match_and_errors():
    stored = _real_histograms()
    for method in _METHODS:
        i, score = best_match(stored[3], stored, method)
        assert i == 3
        assert score == pytest.approx(1.0 if HIGHER_IS_BETTER[method] else 0.0, abs=1e-5)
    assert compare_hist_many(stored[0], stored[1], "correlation").shape == ()
    with pytest.raises(ValueError):
        compare_hist_many(stored[0], stored, "emd")
    with pytest.raises(ValueError):
        compare_hist_many(stored[0][:10], stored)


@settings(max_examples=15, deadline=None)
@given(rows=st.integers(1, 900), seed=st.integers(0, 2**16), method=st.sampled_from(["chisqr", "intersection"]))
@example(rows=513, seed=1, method="chisqr")
def test_row_wise_comparisons_in_row_blocks_are_one_pass(rows: int, seed: int, method: str) -> None:
    """chisqr and intersection run in row blocks above ``BLOCK_ROWS`` rows (float32 rows converted per
    block): the same numbers as one pass over the float64 matrix."""
    import kinrec.features._color_hist as color_hist

    rng = np.random.default_rng(seed)
    h = rng.random((rows, 960)) ** 4
    h[:, rng.random(960) < 0.3] = 0
    h = (h / np.maximum(h.sum(axis=1, keepdims=True), 1e-12)).astype(np.float32)
    q = h[rng.integers(rows)]
    blocked = compare_hist_many(q, h, method)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(color_hist, "BLOCK_ROWS", 10**9)
        assert np.array_equal(blocked, compare_hist_many(q, h.astype(np.float64), method))
