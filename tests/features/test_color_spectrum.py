"""The Hough pipeline's colour spectrum (hue | saturation | intensity histograms) and w_CS."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from image_views import milk_view

from kinrec.features._color_spectrum import HUE_BINS, INT_BINS, SAT_BINS, color_fitness, color_spectrum


def test_parts_and_bins():
    # pure red: hue 0 (bin 0) with saturation 1 (last bin), intensity 85 (bin 85 * 16 / 256 = 5).
    red = color_spectrum(np.array([[255, 0, 0]] * 4, np.uint8))
    assert red.shape == (HUE_BINS + SAT_BINS + INT_BINS,) and red.dtype == np.float32
    hue, sat, inten = np.split(red, [HUE_BINS, HUE_BINS + SAT_BINS])
    assert hue[0] == 1 and sat[-1] == 1 and inten[5] == 1
    # pure blue: hue 240 deg -> bin 24 of 36
    assert color_spectrum(np.array([[0, 0, 255]], np.uint8))[24] == 1
    # grey has no hue (saturation weight 0): the hue part stays empty, the others sum to 1
    grey = color_spectrum(np.array([[128, 128, 128], [40, 40, 40]], np.uint8))
    assert not grey[:HUE_BINS].any()
    assert grey[HUE_BINS:HUE_BINS + SAT_BINS].sum() == pytest.approx(1) and grey[HUE_BINS] == 1
    assert grey[HUE_BINS + SAT_BINS:].sum() == pytest.approx(1)
    assert not color_spectrum(np.zeros((0, 3), np.uint8)).any()


def test_real_object_spectrum():
    view = milk_view()
    cs = color_spectrum(view.rgb[view.mask])
    for part in np.split(cs, [HUE_BINS, HUE_BINS + SAT_BINS]):
        assert part.sum() == pytest.approx(1, abs=1e-5)
    assert color_fitness(cs, cs) == pytest.approx(1.0)
    # the carton against the carpet around it
    ring = ~view.mask
    ring[:150] = ring[260:] = False
    assert color_fitness(cs, color_spectrum(view.rgb[ring])) < 0.9


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31))
def test_pixel_order_does_not_matter_and_cv2_correl_agrees(seed):
    import cv2

    rng = np.random.default_rng(seed)
    colors = rng.integers(0, 256, (rng.integers(1, 300), 3), dtype=np.uint8)
    a = color_spectrum(colors)
    assert np.array_equal(color_spectrum(colors[rng.permutation(len(colors))]), a)
    b = color_spectrum(rng.integers(0, 256, (50, 3), dtype=np.uint8))
    assert color_fitness(a, b) == pytest.approx(cv2.compareHist(a, b, cv2.HISTCMP_CORREL), abs=1e-12)
    assert color_fitness(a, np.stack([a, b])).shape == (2,)
