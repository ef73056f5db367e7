"""Thresholds calibrated from the database's own leave-one-view-out distances."""

from __future__ import annotations

import numpy as np

from kinrec.recognize.calibration import loo_distances, separating_threshold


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
