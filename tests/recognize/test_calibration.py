"""Thresholds calibrated from the database's own leave-one-view-out distances."""

from __future__ import annotations

import numpy as np

from kinrec.recognize.calibration import calibrate_arrays, f1_threshold, loo_distances, separating_threshold


def test_separating_threshold_splits_two_groups() -> None:
    known = np.array([10.0, 12, 15, 20, 25])
    unknown = np.array([60.0, 70, 80, 95])
    t = separating_threshold(known, unknown)
    assert 25 <= t <= 60


def test_loo_distances_same_and_other() -> None:
    m = np.array([[1, 0, 0], [1, 0.1, 0], [0, 0, 1], [0, 0.1, 1]], np.float32) * 100
    names = np.array(["a", "a", "b", "b"])
    same, other = loo_distances(m, names)
    assert np.all(same < other)
    assert np.isclose(same[0], same[1])


def test_f1_threshold_by_hand() -> None:
    # accepted up to t:  10: TP1 FP0 -> 2/6;  20: TP2 -> 4/7;  30: +FP -> 4/8;  40: TP3 FP1 -> 6/9 (best);
    # 50: FP2 -> 6/10. The threshold sits between 40 and the next distance.
    d = np.array([30.0, 10, 50, 20, 40])
    ok = np.array([False, True, False, True, True])
    assert f1_threshold(d, ok) == 45.0


def test_f1_threshold_takes_equal_distances_together() -> None:
    # 10 and 10 (one right, one wrong) can only be accepted together: 2/5, then 20 adds a TP: 4/6.
    assert f1_threshold(np.array([10.0, 10, 20]), np.array([True, False, True])) == 30.0
    assert f1_threshold(np.array([5.0, 7]), np.array([False, False])) == float("inf")


def test_fpfh_hue_threshold_is_the_lovo_f1_maximum() -> None:
    # Two tight objects and one single-view object (an unknown for leave-one-view-out): the threshold
    # keeps both objects' views and rejects the single view's nearest (wrong) match.
    rng = np.random.default_rng(0)
    base = rng.random((3, 255)).astype(np.float32) * 100
    m = np.concatenate([base[0] + rng.random((4, 255)) * 3, base[1] + rng.random((4, 255)) * 3, base[2:3]])
    names = np.array(["a"] * 4 + ["b"] * 4 + ["c"])
    stats = calibrate_arrays({"fpfh_hue": m.astype(np.float32)}, names)
    same, other = loo_distances(m.astype(np.float32), names)
    assert same[:8].max() < stats["fpfh_hue_unknown"] < other[8]
    assert "fpfh_hue_unknown_balanced" in stats
