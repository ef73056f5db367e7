"""The Hough spectrum (Mateo Sanguino & Ponce Gomez): contour, transform, spectrum, fitness."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from image_views import mask_center, milk_view, rotate

from kinrec.features._hough import (
    clean_mask,
    fused_fitness,
    hough_spectrum,
    hough_transform,
    mask_contour,
    mask_hough_spectrum,
    sample_contour,
    spectrum_correlation,
    spectrum_fitness,
    theta_bins,
)

STEPS = st.sampled_from([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 9.0, 10.0])


def _points(seed: int, n: int = 100) -> np.ndarray:
    """A generic contour-like point set: a noisy polygon (generic floats, no point on a bin edge)."""
    rng = np.random.default_rng(seed)
    corners = rng.uniform(-80, 80, (rng.integers(3, 7), 2))
    t = rng.uniform(0, len(corners), n)
    i = t.astype(int)
    f = (t - i)[:, None]
    return corners[i] * (1 - f) + corners[(i + 1) % len(corners)] * f + rng.normal(0, 0.3, (n, 2))


def _rot(phi_deg: float) -> np.ndarray:
    a = np.deg2rad(phi_deg)
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def test_theta_bins_cover_half_a_turn():
    assert np.array_equal(theta_bins(5), np.arange(0, 180, 5))
    assert len(theta_bins(1)) == 180 and len(theta_bins(10)) == 18
    for bad in (7, 8, 0.5, 12, 0):
        with pytest.raises(ValueError):
            theta_bins(bad)


def test_transform_counts_points_on_lines():
    # Ten points on the horizontal line y = 3 (and one off it): at theta = 90 deg (normal along +y)
    # they share one rho bin; at theta = 0 they spread over rho.
    pts = np.array([[x, 3.0] for x in range(10)] + [[4.5, 20.0]])
    ht = hough_transform(pts, step=5, rho_bins=16)
    assert ht.shape == (36, 33) and ht.dtype == np.int64
    assert (ht.sum(axis=1) == len(pts)).all()
    assert ht[18].max() == 10  # theta = 90
    assert ht[0].max() < 5
    hs = hough_spectrum(pts, step=5, rho_bins=16)
    assert hs.dtype == np.float32 and hs.max() == 1.0 and hs.argmax() == 18
    assert not hough_spectrum(np.zeros((0, 2))).any()


def test_spectrum_has_no_loop_over_points_cost():
    # "all" contour points of a big mask go through one vectorised bincount: same result as 100 copies
    # of each point (votes scale, the normalised spectrum does not).
    pts = _points(0, 500)
    assert np.allclose(hough_spectrum(np.repeat(pts, 3, axis=0)), hough_spectrum(pts), atol=1e-6)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31), shift=st.tuples(st.floats(-300, 300), st.floats(-300, 300)), step=STEPS)
def test_translation_leaves_spectrum_unchanged(seed, shift, step):
    pts = _points(seed)
    assert np.array_equal(hough_transform(pts + shift, step=step), hough_transform(pts, step=step))


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31), k=st.integers(-400, 400), step=STEPS)
def test_rotation_shifts_spectrum_circularly(seed, k, step):
    # p' = R(phi) p with phi = k * step: HS'(theta) = HS(theta - phi), a circular shift by k bins,
    # including rotations past 180 degrees (the line normal flips, rho changes sign).
    pts = _points(seed)
    phi = k * step
    hs = hough_spectrum(pts, step=step)
    hs_rot = hough_spectrum(pts @ _rot(phi).T, step=step)
    assert np.allclose(hs_rot, np.roll(hs, k), atol=1e-6)
    w, est = spectrum_fitness(hs_rot, hs, step=step)
    assert w == pytest.approx(1.0)
    assert min(abs(est - phi % 180), 180 - abs(est - phi % 180)) < 1e-6


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31), scale=st.floats(0.1, 10.0), step=STEPS)
def test_scale_leaves_spectrum_shape(seed, scale, step):
    pts = _points(seed)
    assert np.allclose(hough_spectrum(pts * scale, step=step), hough_spectrum(pts, step=step), atol=1e-6)


def test_rotation_mod_180_is_the_same_spectrum():
    pts = _points(3)
    assert np.allclose(hough_spectrum(pts @ _rot(180).T), hough_spectrum(pts), atol=1e-6)


def test_clean_mask_fills_holes_drops_speckle_keeps_pieces():
    m = np.zeros((60, 80), bool)
    m[10:40, 5:30] = True      # piece 1
    m[10:40, 40:60] = True     # piece 2 (an occluder cut the object in two)
    m[20, 15] = False          # a one-pixel depth hole
    m[55, 75] = True           # speckle
    c = clean_mask(m)
    assert c[20, 15] and not c[55, 75]
    assert c[10:40, 5:30].all() and c[10:40, 40:60].all()
    assert not c[10:40, 33:37].any()  # a 10-pixel gap is not closed


def test_mask_contour_and_even_sampling():
    m = np.zeros((100, 120), bool)
    m[20:70, 30:90] = True
    c = mask_contour(m)
    assert c.dtype == np.int32 and len(np.unique(c, axis=0)) == len(c)
    # Canny's edge runs along the mask border, within a pixel of it.
    assert c[:, 0].min() >= 28 and c[:, 0].max() <= 90 and c[:, 1].min() >= 18 and c[:, 1].max() <= 70
    s = sample_contour(c, 40)
    assert s.shape == (40, 2) and s.dtype == np.float64
    gaps = np.linalg.norm(np.diff(s, axis=0), axis=1)
    perimeter = 2 * (50 + 60)
    assert np.allclose(gaps, perimeter / 40, rtol=0.3)  # evenly spaced (corners cut the chord)
    assert len(sample_contour(c, "all")) == len(c)
    assert len(sample_contour(c, 10 * len(c))) == len(c)
    assert mask_contour(np.zeros((10, 10), bool)).shape == (0, 2)
    # A mask touching the image border still has a closed contour there.
    edge = np.zeros((50, 50), bool)
    edge[:20, :20] = True
    ce = mask_contour(edge)
    assert (ce[:, 0] <= 0).any() and (ce[:, 1] <= 0).any()


def test_correlation_peaks_at_the_shift():
    rng = np.random.default_rng(1)
    b = rng.uniform(0.2, 1.0, (4, 36))
    a = np.roll(b[2], 7)
    c = spectrum_correlation(a, b)
    assert c.shape == (4, 36) and c[2].argmax() == 7 and c[2, 7] == pytest.approx(1.0)
    w, rot = spectrum_fitness(a, b, step=5)
    assert w.shape == (4,) and w.argmax() == 2 and rot[2] == pytest.approx(35.0)
    cz = spectrum_correlation(a, b, zero_mean=True)
    assert cz[2, 7] == pytest.approx(1.0) and cz.min() >= -1 - 1e-9
    with pytest.raises(ValueError):
        spectrum_correlation(a, b[:, :18])
    assert fused_fitness(0.2, 0.8, 0.25) == pytest.approx(0.25 * 0.2 + 0.75 * 0.8)
    with pytest.raises(ValueError):
        fused_fitness(0.2, 0.8, 1.5)


@pytest.mark.parametrize("step", [5.0, 10.0])
def test_real_view_against_itself_rotated_30_degrees(step):
    # Acceptance (issue 9): a real object mask rotated in-plane by 30 degrees with cv2.warpAffine
    # scores >= 0.99 with a rotation estimate within one step of 30 degrees.
    view = milk_view()
    rotated = rotate(view.mask, -30, center=mask_center(view.mask), nearest=True)  # phi = +30
    ref = mask_hough_spectrum(view.mask, step=step)
    w, est = spectrum_fitness(mask_hough_spectrum(rotated, step=step), ref, step=step)
    assert w >= 0.99
    assert abs(est - 30) <= step
    # ... and a different shape scores lower than the rotated self.
    box = np.zeros_like(view.mask)
    box[100:300, 200:260] = True
    assert spectrum_fitness(mask_hough_spectrum(box, step=step), ref, step=step)[0] < w


def test_real_mosd_objects_rotated(data_dir):
    # The same acceptance on mOSD learn objects (a box and a cylinder), both rotation directions.
    from kinrec.io.groundtruth import gt_objects, load_groundtruth
    from kinrec.io.pcd import read_pcd

    gt = load_groundtruth(data_dir / "mosd" / "groundtruth_learn.json")
    for stem in ("learn0", "learn40"):
        frame = read_pcd(data_dir / "mosd" / "learn" / f"{stem}.pcd")
        mask = gt_objects(frame, gt.scene(stem))[0].mask
        ref = mask_hough_spectrum(mask)
        for angle, phi in ((-30, 30), (30, 150)):
            rotated = rotate(mask, angle, center=mask_center(mask), nearest=True)
            w, est = spectrum_fitness(mask_hough_spectrum(rotated), ref)
            assert w >= 0.99, (stem, angle)
            assert min(abs(est - phi), 180 - abs(est - phi)) <= 5, (stem, angle, est)
