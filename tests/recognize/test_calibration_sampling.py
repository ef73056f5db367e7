"""Bounded calibration (issue 15): at or below ``CALIBRATION_QUERY_VIEWS`` views every calibration
gives exactly the former figures; above it, a seeded per-object stratified sample of query views,
each still compared with every view."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from _calibration_views import small_database

from kinrec.recognize import thresholds
from kinrec.recognize.calibration import calibrate_vfh, loo_distances
from kinrec.recognize.color_hist import color_hist_threshold
from kinrec.recognize.combiner import EvidenceModel, training_evidence
from kinrec.recognize.registry import calibrate_all
from kinrec.recognize.thresholds import calibration_queries

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "calibration_small_stats.json"
"""``calibrate_all(small_database())`` as computed by kinrec before the query bound (commit 0af12c6,
every view a query), JSON round-tripped; its ``fused_combiner`` entry re-made by version 3 of the
combiner (a new fit of the same leave-one-scene-out rows), and the color-hist cohort and per-object
thresholds added (issue 9's second round; every earlier key unchanged)."""


def _without_versions(stats: dict) -> dict:
    """The stats without the fused combiner's ``trained_on`` note (it names library versions)."""
    out = json.loads(json.dumps(stats))
    out.get("fused_combiner", {}).pop("trained_on", None)
    return out


def test_stats_at_or_below_the_bound_are_the_former_ones() -> None:
    models = small_database()
    assert len(models.names) <= thresholds.CALIBRATION_QUERY_VIEWS
    stats = _without_versions(calibrate_all(models))
    golden = _without_versions(json.loads(GOLDEN.read_text()))
    assert set(stats) >= {"vfh_unknown", "fpfh_hue_unknown", "hough_threshold", "color_hist_bhattacharyya",
                          "fused_combiner", "per_object"}
    assert stats == golden


def test_queries_are_every_view_up_to_the_limit() -> None:
    names = np.repeat(["a", "b", "c"], [5, 1, 4])
    assert np.array_equal(calibration_queries(names, limit=10), np.arange(10))
    assert np.array_equal(calibration_queries(names, limit=100), np.arange(10))
    assert len(calibration_queries(names, limit=9)) < 10


def test_query_sample_is_stratified_and_seeded() -> None:
    counts = [40, 80, 160, 320, 400, 1]
    names = np.random.default_rng(0).permutation(np.repeat([f"o{i}" for i in range(len(counts))], counts))
    limit = 200
    q = calibration_queries(names, limit=limit)
    assert np.array_equal(q, np.unique(q))  # ascending, no view twice
    assert abs(len(q) - limit) <= len(counts)
    picked = {n: int((names[q] == n).sum()) for n in np.unique(names)}
    for i, c in enumerate(counts):
        assert picked[f"o{i}"] == max(1, round(limit * c / len(names)))  # every object, in proportion
    assert np.array_equal(q, calibration_queries(names, limit=limit))  # deterministic
    assert not np.array_equal(q, calibration_queries(names, limit=limit, seed=1))


def test_sampled_queries_keep_their_exact_distances() -> None:
    # each sampled query is still compared with every view: its figures are those of the full scan
    models = small_database()
    m, names = models.descriptors["vfh"], models.names
    same, other = loo_distances(m, names)
    q = calibration_queries(names, limit=12)
    same_q, other_q = loo_distances(m, names, q)
    assert len(q) < len(names)
    assert np.array_equal(same_q, same[q]) and np.array_equal(other_q, other[q])


def test_above_the_bound_every_calibration_uses_the_sample(monkeypatch: pytest.MonkeyPatch) -> None:
    models = small_database()
    exact = calibrate_vfh(models)
    monkeypatch.setattr(thresholds, "CALIBRATION_QUERY_VIEWS", 14)
    q = calibration_queries(models.names)
    assert len(q) < len(models.names)
    sampled = calibrate_vfh(models)
    assert sampled == calibrate_vfh(models)  # seeded
    assert sampled["per_object"].keys() == exact["per_object"].keys()
    assert all(sampled["per_object"][n]["views"] == exact["per_object"][n]["views"] for n in exact["per_object"])
    same, other = loo_distances(models.descriptors["vfh"], models.names, q)
    assert sampled["vfh_unknown"] == thresholds.separating_threshold(same, other)
    ev = EvidenceModel(models)
    _, _, groups = training_evidence(models, ev)
    assert set((groups // 2).tolist()) <= set(q.tolist())
    assert len(set((groups // 2).tolist())) > len(q) // 2
    h = models.descriptors["hs_hist"]
    assert np.isfinite(color_hist_threshold(h, models.names, "bhattacharyya"))
