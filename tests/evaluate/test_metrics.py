"""Metrics against hand-computed cases, and properties that must hold for any input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.evaluate import metrics as M


def test_precision_recall_f1_hand_case():
    p, r, f1 = M.precision_recall_f1(tp=3, fp=1, fn=2)
    assert p == 0.75 and r == 0.6 and f1 == pytest.approx(2 * 0.75 * 0.6 / 1.35)
    p, r, f1 = M.precision_recall_f1(0, 0, 4)
    assert math.isnan(p) and r == 0 and f1 == 0


def test_identity_scores_reference_protocol():
    # detections: right name on known; wrong name on known; unknown-reported on known; named on an
    # unknown object; named on nothing; unknown on nothing
    truth = ["a", "b", "c", "z", None, None]
    pred = ["a", "a", "unknown", "b", "c", "unknown"]
    known = [True, True, True, False, False, False]
    s = M.identity_scores(truth, pred, known, n_known_gt=5)  # 2 known objects were never segmented
    assert (s["tp"], s["fp"], s["fn"], s["n_named"]) == (1, 3, 4, 4)
    assert s["precision"] == 0.25 and s["recall"] == 0.2
    assert s["fp_breakdown"] == {"unmatched": 1, "on_known_object": 1, "on_unknown_object": 1}
    assert s["fn_breakdown"] == {"not_segmented": 2, "reported_unknown": 1, "wrong_name": 1}
    assert sum(s["fn_breakdown"].values()) == s["fn"]
    assert sum(s["fp_breakdown"].values()) == s["fp"]


def test_per_class_and_macro():
    truth = ["a", "a", "b", None]
    pred = ["a", "b", "b", "a"]
    known = [True, True, True, False]
    pc = M.per_class_scores(truth, pred, known, known_gt_names=["a", "a", "b", "c"])
    assert pc["a"] == {"n_gt": 2, "tp": 1, "fp": 1, "fn": 1, "precision": 0.5, "recall": 0.5, "f1": 0.5}
    assert (pc["b"]["tp"], pc["b"]["fp"], pc["b"]["fn"]) == (1, 1, 0)
    assert math.isnan(pc["c"]["precision"]) and pc["c"]["recall"] == 0
    assert M.macro_average(pc, "f1") == pytest.approx((0.5 + 2 / 3 + 0) / 3)


def test_accuracy_counts_unknown_rejections():
    assert M.accuracy(["a", "b", "u", "u"], ["a", "a", "unknown", "b"], [True, True, False, False]) == 0.5
    assert math.isnan(M.accuracy([], [], []))


def test_confusion_matrix():
    m = M.confusion_matrix(["a", "a", "b", M.NO_OBJECT, "a"], ["a", "b", "b", "a", M.MISSED],
                           rows=["a", "b", M.NO_OBJECT], cols=["a", "b", M.MISSED])
    np.testing.assert_array_equal(m, [[1, 1, 1], [0, 1, 0], [1, 0, 0]])


def test_distance_bins_round_to_cm():
    d = [0.50, 0.8049, 0.806, 1.10, 1.104, 1.106, 1.50, 1.506, 0.49, None, float("nan")]
    np.testing.assert_array_equal(M.distance_bin(d), [0, 0, 1, 1, 1, 2, 2, -1, -1, -1, -1])


def test_roc_hand_case_and_ties():
    fpr, tpr, thr = M.roc_curve([0.9, 0.8, 0.8, 0.3], [True, False, True, False])
    np.testing.assert_allclose(fpr, [0, 0, 0.5, 1])
    np.testing.assert_allclose(tpr, [0, 0.5, 1, 1])
    assert thr[0] == np.inf and list(thr[1:]) == [0.9, 0.8, 0.3]
    # positives above negatives: 1 of 4 pairs tied (0.8 vs 0.8) -> AUC = (3 + 0.5) / 4
    assert M.auc(fpr, tpr) == pytest.approx(0.875)
    assert math.isnan(M.auc(*M.roc_curve([0.2, 0.4], [True, True])[:2]))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 5), st.booleans()), min_size=2, max_size=40))
def test_auc_is_the_mann_whitney_probability(items):
    scores = [s for s, _ in items]
    pos = [y for _, y in items]
    if all(pos) or not any(pos):
        return
    fpr, tpr, _ = M.roc_curve(scores, pos)
    p = [s for s, y in items if y]
    n = [s for s, y in items if not y]
    u = sum((a > b) + 0.5 * (a == b) for a in p for b in n) / (len(p) * len(n))
    assert M.auc(fpr, tpr) == pytest.approx(u)
    assert np.all(np.diff(fpr) >= 0) and np.all(np.diff(tpr) >= 0)


def test_rates_at_operating_point():
    accepted = [True, False, True, False, False]
    tpr, tnr = M.rates_at_operating_point(accepted, [True, True, False, False, False])
    assert tpr == 0.5 and tnr == pytest.approx(2 / 3)


def test_precision_recall_curve_and_ap():
    # ranked: pos, neg, pos, neg; 4 relevant objects in all (2 never detected)
    p, r, t = M.precision_recall_curve([0.9, 0.7, 0.5, 0.2], [True, False, True, False], n_relevant=4)
    np.testing.assert_allclose(p, [1, 0.5, 2 / 3, 0.5])
    np.testing.assert_allclose(r, [0.25, 0.25, 0.5, 0.5])
    assert M.average_precision(p, r) == pytest.approx(0.25 * 1 + 0.25 * 2 / 3)


def test_distance_statistics_and_best_threshold():
    d = [10.0, 20.0, 30.0, 40.0, float("inf")]
    c = [True, True, False, True, False]
    s = M.distance_statistics(d, c)
    assert s["n_correct"] == 3 and s["mean_correct"] == pytest.approx(70 / 3) and s["n_wrong"] == 1
    assert s["mean_wrong"] == 30.0 and s["std_wrong"] == 0.0
    best = M.best_f1_threshold(d, c, n_relevant=4)
    # t=20: TP 2, FP 0, FN 2 -> 0.667; t=40: TP 3, FP 1, FN 1 -> 0.75 (the best); inf: TP 3 FP 2 -> 0.667
    assert best["threshold"] == 40.0 and best["f1"] == pytest.approx(0.75) and best["tp"] == 3


def test_timing_statistics():
    s = M.timing_statistics([10.0, 20.0, 30.0])
    assert s["mean"] == 20.0 and s["min"] == 10.0 and s["max"] == 30.0 and s["n"] == 3
    assert s["std"] == pytest.approx(np.sqrt(200 / 3)) and s["fps"] == 50.0
    assert M.timing_statistics([])["n"] == 0


def _rot_z(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def test_pose_errors():
    assert M.rotation_error(_rot_z(30), _rot_z(-15)) == pytest.approx(45.0)
    assert M.rotation_error(np.eye(3), np.eye(3)) == pytest.approx(0.0, abs=1e-6)
    assert M.translation_error([0, 0, 1], [0.03, 0.04, 1]) == pytest.approx(0.05)


@settings(max_examples=40, deadline=None)
@given(st.floats(-179, 179), st.floats(-179, 179))
def test_rotation_error_is_symmetric_and_invariant(a, b):
    r1, r2 = _rot_z(a), _rot_z(b)
    expected = abs((a - b + 180) % 360 - 180)
    assert M.rotation_error(r1, r2) == pytest.approx(expected, abs=1e-4)
    q = _rot_z(17) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    assert M.rotation_error(q @ r1, q @ r2) == pytest.approx(M.rotation_error(r1, r2), abs=1e-4)


def test_roc_auc_shortcut():
    assert M.roc_auc([0.9, 0.8, 0.8, 0.3], [True, False, True, False]) == pytest.approx(0.875)
