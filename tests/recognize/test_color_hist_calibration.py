"""``color-hist``'s second-round unknown rules: the cohort score and per-object (class-conditional)
open-set thresholds, on synthetic scores and on a small synthetic database of plain-coloured objects
(real OpenCV histograms)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_color_hist_unknown import COLOURS, _colors, _points, _query

from kinrec.errors import InputError
from kinrec.frame import Frame
from kinrec.recognize.color_hist import (
    ColorHistConfig,
    ColorHistPipeline,
    calibrate_color_hist,
    cohort_score,
    object_distances,
    open_set_f1_threshold,
    open_set_queries,
    open_set_threshold,
    per_object_thresholds,
    view_scenes,
)
from kinrec.recognize.description import describe_view
from kinrec.recognize.training import build_models


def test_object_distances_take_each_objects_best_view():
    dist = np.array([[0.4, 0.2, 0.5, np.inf], [0.1, 0.3, np.inf, np.inf]])
    objects = np.array([0, 0, 1, 1])
    out = object_distances(dist, objects, 3)
    assert out.tolist() == [[0.2, 0.5, np.inf], [0.1, np.inf, np.inf]]  # object 2 has no view


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_views=st.integers(1, 30), n_objects=st.integers(1, 6))
def test_object_distances_match_the_plain_minimum(seed, n_views, n_objects):
    rng = np.random.default_rng(seed)
    objects = rng.integers(0, n_objects, n_views)
    dist = np.where(rng.random((3, n_views)) < 0.2, np.inf, rng.random((3, n_views)))
    out = object_distances(dist, objects, n_objects)
    for o in range(n_objects):
        expect = dist[:, objects == o].min(axis=1) if (objects == o).any() else np.full(3, np.inf)
        assert np.array_equal(out[:, o], expect)


def test_open_set_f1_threshold_halfway_and_weighted():
    score = np.array([0.1, 0.2, 0.25, 0.3, 0.4])
    correct = np.array([True, True, False, True, False])
    known = np.array([True, True, True, True, False])
    # accepting up to 0.3: TP 3, FP 1, FN 1 (F1 0.75) beats stopping at 0.2 (TP 2, FN 2: 0.667)
    t = open_set_f1_threshold(score, correct, int(known.sum()))
    assert t == pytest.approx(0.35)  # halfway to the next larger score
    assert open_set_f1_threshold(score, correct, 4, np.ones(5)) == t
    # the right query at 0.3 weighs little: stop before the wrong one at 0.25
    light = np.array([1.0, 1.0, 1.0, 0.05, 1.0])
    assert open_set_f1_threshold(score, correct, float(light[known].sum()), light) == pytest.approx(0.225)
    assert open_set_f1_threshold(score, np.zeros(5, bool), 4) == np.inf  # nothing rightly accepted


def test_cohort_score_is_the_ratio_to_the_other_objects_mean():
    objdist = np.array([[0.2, 0.4, 0.6], [0.5, 0.5, np.inf], [0.3, np.inf, np.inf], [np.inf, np.inf, np.inf]])
    best, s = cohort_score(objdist)
    assert best.tolist()[:3] == [0, 0, 0]
    assert s[0] == pytest.approx(0.2 / 0.5)  # mean of 0.4 and 0.6
    assert s[1] == pytest.approx(1.0)  # as near to the other object: no evidence
    assert s[2] == 1.0 and s[3] == np.inf  # no other object; no candidate at all
    # a chosen object other than the nearest (keypoints overruled the colours): a ratio above 1
    _, s_chosen = cohort_score(objdist[:1], np.array([2]))
    assert s_chosen[0] == pytest.approx(0.6 / 0.3)
    # scale-free: a query farther from every object by one factor keeps its score
    assert cohort_score(objdist[:1] * 1.7)[1][0] == pytest.approx(s[0])


def _queries(tight_known, tight_unknown, wide_known, wide_unknown):
    """Open-set queries naming object 0 (tight) or 1 (wide): right known ones and unknown ones."""
    groups = [(tight_known, 0, True), (tight_unknown, 0, False), (wide_known, 1, True), (wide_unknown, 1, False)]
    score = np.concatenate([g[0] for g in groups])
    objects = np.concatenate([np.full(len(g[0]), g[1]) for g in groups])
    known = np.concatenate([np.full(len(g[0]), g[2]) for g in groups])
    return score, known.copy(), known, objects


def test_per_object_thresholds_a_tight_object_rejects_what_a_wide_one_accepts():
    score, correct, known, objects = _queries(np.linspace(0.05, 0.15, 10), np.linspace(0.30, 0.40, 10),
                                              np.linspace(0.20, 0.50, 10), np.linspace(0.70, 0.80, 10))
    t_obj, t = per_object_thresholds(score, correct, known, objects, 3, shrink=0.0)
    assert 0.15 <= t_obj[0] < 0.30 and 0.50 <= t_obj[1] < 0.70  # each between its own right and wrong
    assert t_obj[2] == t  # an object that named nothing keeps the global threshold
    probe = 0.45  # as far as the wide object's right matches: too far for the tight one
    assert probe > t_obj[0] and probe <= t_obj[1]
    # shrinking pulls every object toward the global threshold, all the way as m grows
    t_mid, _ = per_object_thresholds(score, correct, known, objects, 3, shrink=20.0)
    assert t_obj[0] < t_mid[0] and t_mid[1] < t_obj[1]
    t_far, _ = per_object_thresholds(score, correct, known, objects, 3, shrink=1e9)
    assert t_far == pytest.approx(np.full(3, t))
    # an object with no right match keeps the global threshold even with wrong ones
    correct_none = correct & (objects != 1)
    t_none, t2 = per_object_thresholds(score, correct_none, known, objects, 3, shrink=0.0)
    assert t_none[1] == t2


def _db(spread: dict[str, float]):
    """Objects of ``COLOURS`` in four scenes; each scene's light shifts object o's colour by
    ``spread[o]`` per channel (a tight object barely changes, a wide one a lot)."""
    rng = np.random.default_rng(0)
    records = []
    for scene in range(4):
        for k, (name, rgb) in enumerate(COLOURS.items()):
            light = rng.normal(0, spread[name], 3)
            frame = Frame(points=_points(rng), colors=_colors(rng, np.clip(np.add(rgb, light), 0, 255)))
            records.append(describe_view(frame, name=name, source=f"s{scene}.pcd#[{k}]"))
    return build_models(records)


@pytest.fixture(scope="module")
def spread_db():
    return _db({"red": 2.0, "green": 35.0, "blue": 8.0, "yellow": 8.0})


def test_calibration_stores_per_object_thresholds_a_wide_object_looser(spread_db):
    stats = calibrate_color_hist(spread_db)
    for score in ("nndr", "cohort"):
        per = stats[f"color_hist_bhattacharyya_{score}_per_object"]
        assert set(per) == set(COLOURS) and all(np.isfinite(list(per.values())))
        assert per["red"] < per["green"]  # the tight red is strict, the wide green loose
        # the global thresholds are the open-set ones of each score
        assert stats[f"color_hist_bhattacharyya_{score}"] == open_set_threshold(
            spread_db.descriptors["hs_hist"], spread_db.names, "bhattacharyya", view_scenes(spread_db.sources), score)
    q = open_set_queries(spread_db.descriptors["hs_hist"], spread_db.names, "bhattacharyya",
                         view_scenes(spread_db.sources))
    n = int(q["known"].sum())
    assert q["object"].shape == q["score"]["cohort"].shape == (2 * n,)
    assert np.array_equal(q["query"][:n], q["query"][n:])
    # an unknown query never names its own object (it was left out)
    names = np.unique(spread_db.names)
    assert not np.any(names[q["object"][n:]] == spread_db.names[q["query"][n:]])


def test_per_object_pipeline_reads_the_stored_thresholds(spread_db):
    db = spread_db
    saved = dict(db.stats)
    try:
        db.stats.update(calibrate_color_hist(db))
        # a red query lit as far as the wide green object's views vary: the tight red's own
        # threshold rejects it where the global one accepts it (and a green query as far is accepted)
        strict = ColorHistPipeline(db, ColorHistConfig(calibration="per-object"))
        loose = ColorHistPipeline(db)
        assert strict.object_thresholds[list(strict.object_names).index("red")] < loose.threshold
        red_far = _query(np.add(COLOURS["red"], (-40, 25, 25)), 5)
        green_far = _query(np.add(COLOURS["green"], (-25, 30, 30)), 6)
        d_loose = loose.recognize([red_far, green_far])
        d_strict = strict.recognize([red_far, green_far])
        assert d_loose[0].hypotheses[0].name == "red" and d_loose[0].name == "red"
        assert d_strict[0].name == "unknown"
        assert d_strict[1].name == "green"
        cohort = ColorHistPipeline(db, ColorHistConfig(unknown="cohort", calibration="per-object"))
        assert cohort.threshold == db.stats["color_hist_bhattacharyya_cohort"]
        assert cohort.recognize([_query(COLOURS["blue"], 7)])[0].name == "blue"
        with pytest.raises(InputError, match="calibration must be"):
            ColorHistPipeline(db, ColorHistConfig(calibration="per-class"))
    finally:
        db.stats.clear()
        db.stats.update(saved)


def test_an_older_database_falls_back_to_the_global_threshold_with_a_note(spread_db):
    db = spread_db
    saved = dict(db.stats)
    try:
        stats = calibrate_color_hist(db)
        assert "color_hist_bhattacharyya_nndr_per_object" in db.stats  # build_models stored them
        for key in [k for k in db.stats if k.endswith("_per_object") and k.startswith("color_hist")]:
            db.stats.pop(key)
        with pytest.warns(UserWarning, match="no per-object"):
            rec = ColorHistPipeline(db, ColorHistConfig(calibration="per-object"))
        assert "re-train" in rec.note
        assert np.all(rec.object_thresholds == stats["color_hist_bhattacharyya_nndr"])
        # a database calibrated before the cohort score: its global threshold is computed at load
        db.stats.pop("color_hist_bhattacharyya_cohort")
        assert ColorHistPipeline(db, ColorHistConfig(unknown="cohort")).threshold == stats[
            "color_hist_bhattacharyya_cohort"]
        assert ColorHistPipeline(db).note == ""
    finally:
        db.stats.clear()
        db.stats.update(saved)
