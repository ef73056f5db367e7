"""Reliability table and expected calibration error (evaluate/calibration.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.evaluate.calibration import reliability


def test_perfectly_calibrated_bins_have_zero_ece() -> None:
    # 10 detections at 0.2 with 2 right, 10 at 0.8 with 8 right
    conf = [0.2] * 10 + [0.8] * 10
    right = [True] * 2 + [False] * 8 + [True] * 8 + [False] * 2
    r = reliability(conf, right)
    assert r["ece"] == pytest.approx(0.0)
    assert r["count"][2] == 10 and r["count"][8] == 10 and sum(r["count"]) == 20


def test_overconfident_gap_is_the_ece() -> None:
    r = reliability([0.95] * 4, [True, False, False, True])
    assert r["ece"] == pytest.approx(0.45)
    assert r["mce"] == pytest.approx(0.45)
    assert r["count"][9] == 4  # 1.0 and 0.95 fall in the last bin


def test_confidence_one_lands_in_the_last_bin() -> None:
    assert reliability([1.0], [True])["count"][-1] == 1


def test_empty_and_mismatched() -> None:
    assert np.isnan(reliability([], [])["ece"])
    with pytest.raises(ValueError):
        reliability([0.1, 0.2], [True])


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 1), st.booleans()), min_size=1, max_size=60))
def test_ece_bounded_by_mce(pairs) -> None:
    conf, right = zip(*pairs)
    r = reliability(conf, right)
    assert 0.0 <= r["ece"] <= r["mce"] + 1e-12 <= 1.0 + 1e-12


def test_reliability_plot_is_written(tmp_path) -> None:
    from kinrec.evaluate.calibration import plot_reliability

    rng = np.random.default_rng(0)
    conf = rng.random(200)
    report = {"dataset": "x/learn", "method": "fused", "split": "leave-one-scene-out",
              "calibration": reliability(conf, rng.random(200) < conf)}
    path = plot_reliability(report, tmp_path / "reliability.png")
    assert path.stat().st_size > 5000
    assert report["calibration"]["ece"] < 0.15  # outcomes drawn at the stated probability
