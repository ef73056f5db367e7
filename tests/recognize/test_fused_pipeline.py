"""The ``fused`` pipeline (recognize/fused.py) end to end on ``samples/`` (the milk carton scene,
trained on ``samples/train``), the stored combiner, an older database without one, and voting by
probabilities (recognize/voting.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from kinrec.recognize import UNKNOWN, Detection, Hypothesis, get_method, make_recognizer
from kinrec.recognize.combiner import COMBINER_VERSION
from kinrec.recognize.fused import STATS_KEY, FusedConfig, FusedPipeline
from kinrec.recognize.voting import MultiFrameVote, detection_probabilities, mean_log_probability


def test_training_stores_the_combiner(models) -> None:
    stored = models.stats[STATS_KEY]
    assert stored["features"] and len(stored["mean"]) == len(stored["features"])
    assert "vfh" in stored["channels"] and "hs_bhattacharyya" in stored["channels"]
    # 10 views, 7 right-name rows: too few for the boosted trees (combiner.MIN_BOOSTED_POSITIVES)
    assert stored["model"] == "logistic" and stored["calibration"] == "platt"
    assert 0.0 < stored["accept"] < 1.0 and stored["platt"][0] > 0  # a larger score stays more probable
    assert get_method("fused").calibrate is not None


def test_names_the_milk_carton_with_a_probability(models, scene) -> None:
    res = make_recognizer("fused", models).recognize(scene)
    named = [d for d in res.detections if d.known]
    assert [d.name for d in named] == ["milk"], [(d.name, d.confidence) for d in res.detections]
    milk = named[0]
    assert 0.5 <= milk.confidence <= 1.0
    total = sum(h.score for h in milk.hypotheses)
    assert total <= 1.0 + 1e-9 and milk.hypotheses[0].name == "milk"
    assert milk.pose is not None and milk.pose.shape == (4, 4)
    np.testing.assert_allclose(milk.pose[:3, :3] @ milk.pose[:3, :3].T, np.eye(3), atol=1e-6)


def test_min_confidence_is_the_accept_knob(models, scene) -> None:
    strict = make_recognizer("fused", models, FusedConfig(min_confidence=1.01)).recognize(scene)
    assert all(d.name == UNKNOWN for d in strict.detections)
    loose = make_recognizer("fused", models, FusedConfig(min_confidence=0.0)).recognize(scene)
    assert all(d.known for d in loose.detections)


def test_database_without_combiner_still_recognises_with_a_note(models, scene) -> None:
    old = dataclasses.replace(models, stats={k: v for k, v in models.stats.items() if k != STATS_KEY})
    with pytest.warns(UserWarning, match="older"):
        pipe = FusedPipeline(old)
    assert pipe.combiner is not None and "older" in pipe.note
    assert _same_fit(pipe.combiner.to_stats(), models.stats[STATS_KEY])


def test_older_combiner_version_is_refitted_with_a_note(models) -> None:
    stored = models.stats[STATS_KEY]
    old = dataclasses.replace(models, stats={**models.stats, STATS_KEY: {**stored, "version": COMBINER_VERSION - 1}})
    with pytest.warns(UserWarning, match="older"):
        pipe = FusedPipeline(old)
    assert pipe.combiner.version == stored["version"] and "older" in pipe.note
    assert _same_fit(pipe.combiner.to_stats(), stored)


def _same_fit(a: dict, b: dict) -> bool:
    """Two stored combiners are the same fit (the note aside, which names library versions)."""
    return {k: v for k, v in a.items() if k != "trained_on"} == {k: v for k, v in b.items() if k != "trained_on"}


def _det(probs: dict[str, float]) -> Detection:
    hyps = [Hypothesis(name=n, category=n, color="", view_id=0, distance=0.0, score=p) for n, p in probs.items()]
    best = max(probs, key=probs.get)
    return Detection(index=0, name=best if probs[best] >= 0.5 else UNKNOWN, confidence=probs[best],
                     centroid=np.zeros(3), hypotheses=hyps)


def test_probabilities_of_a_detection() -> None:
    p = detection_probabilities(_det({"a": 0.6, "b": 0.3}))
    assert p["a"] == 0.6 and p["b"] == 0.3 and p[None] == pytest.approx(0.1)


def test_mean_log_probability_vote_beats_the_majority_when_the_majority_is_unsure() -> None:
    """Two confident frames outweigh three barely-right ones, unlike a majority vote."""
    frames = [{"a": 0.95, "b": 0.04}] * 2 + [{"b": 0.51, "a": 0.45}] * 3
    fused = mean_log_probability([detection_probabilities(_det(f)) for f in frames])
    assert max(fused, key=fused.get) == "a" and sum(fused.values()) == pytest.approx(1.0)
    voter, majority = MultiFrameVote(window=5, probabilistic=True), MultiFrameVote(window=5)
    for f in frames:
        d = _det(f)
        obs = (np.zeros(3), d.name if d.known else None, d.confidence)
        v = voter.update([(*obs, detection_probabilities(d))])[0]
        w = majority.update([obs])[0]
    assert v.name == "a" and w.name == "b"
