"""The fused recogniser's evidence and learned combiner (recognize/combiner.py) on synthetic
descriptor sets: leave-one-scene-out rows, cross-fitted calibration, the stored (pickle-free) form,
determinism."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.db.views import ModelViews
from kinrec.recognize.combiner import (
    COMBINER_VERSION,
    Combiner,
    EvidenceModel,
    _group_weights,
    _scene_of,
    _weighted_best_accept,
    cross_fitted_scores,
    fit_combiner,
    fit_rows,
    training_evidence,
)


def _models(n_objects: int = 6, views: int = 4, seed: int = 0, colour: bool = True) -> ModelViews:
    """Objects with their own VFH and H-S histogram prototypes, each view a noisy copy, view j of
    every object cut from scene j (so leave-one-scene-out leaves the other views of each object)."""
    rng = np.random.default_rng(seed)
    proto_v = rng.random((n_objects, 308)) + 0.05
    proto_h = rng.random((n_objects, 960)) ** 4
    names, sources, vfh, hs, sizes = [], [], [], [], []
    for o in range(n_objects):
        for j in range(views):
            names.append(f"obj{o}")
            sources.append(f"scene{j}.pcd")
            vfh.append(proto_v[o] * (1 + 0.15 * rng.standard_normal(308)).clip(0.1))
            hs.append(proto_h[o] * (1 + 0.2 * rng.standard_normal(960)).clip(0.1))
            sizes.append([0.05 + 0.02 * o, 0.05, 0.1 + 0.03 * o])
    v = len(names)
    descriptors = {"vfh": np.abs(np.array(vfh, np.float32))}
    if colour:
        h = np.array(hs, np.float32)
        descriptors["hs_hist"] = h / h.sum(axis=1, keepdims=True)
    return ModelViews(names=np.array(names), categories=np.array(names), colors=np.full(v, ""),
                      sources=np.array(sources), descriptors=descriptors, centroids=np.zeros((v, 3)),
                      sizes=np.array(sizes, float), n_points=np.zeros(v, np.int64),
                      cloud_points=np.zeros((0, 3), np.float32), cloud_offsets=np.zeros(v + 1, np.int64),
                      cloud_normals=None, poses=np.full((v, 4, 4), np.nan))


def test_evidence_uses_only_the_descriptors_the_database_holds() -> None:
    full = EvidenceModel(_models())
    assert full.channels == ("vfh", "hs_bhattacharyya", "hs_chisqr", "hs_correlation", "hs_intersection")
    shape_only = EvidenceModel(_models(colour=False))
    assert shape_only.channels == ("vfh",)
    assert "vfh_vote" in shape_only.feature_names and "log_height_ratio" in shape_only.feature_names


def test_training_rows_leave_the_query_scene_out() -> None:
    m = _models()
    ev = EvidenceModel(m)
    x, y, groups = training_evidence(m, ev)
    assert x.shape == (len(y), len(ev.feature_names)) and np.isfinite(x).all()
    # the unknown pass (odd groups) removes the query's object: never a right candidate
    assert not y[groups % 2 == 1].any()
    # the known pass: one right candidate at most per query (the other scenes hold the object)
    known = groups % 2 == 0
    per_query = np.bincount(groups[known], weights=y[known].astype(float))
    assert per_query.max() <= 1 and per_query[::2].sum() == len(m.names)


def test_combiner_names_held_out_views_and_rejects_missing_objects() -> None:
    m = _models()
    comb = fit_combiner(m)
    assert comb is not None and comb.version == COMBINER_VERSION
    ev = EvidenceModel(m, comb.channels)
    names = m.names
    scenes = np.array([s for s in m.sources])
    right, unknown_p = 0, []
    for q in range(len(names)):
        query = {k: m.descriptors[k][q] for k in ev.matrices}
        e = ev.evidence(query, m.sizes[q], scenes != scenes[q])
        p, p_unknown = comb.name_probabilities(e.features)
        assert np.all(p >= 0) and p.sum() + p_unknown == pytest.approx(1.0)
        right += e.names[np.argmax(p)] == names[q]
        e_missing = ev.evidence(query, m.sizes[q], (scenes != scenes[q]) & (names != names[q]))
        unknown_p.append(comb.name_probabilities(e_missing.features)[1])
    assert right / len(names) >= 0.9
    assert np.mean(unknown_p) > 0.5  # with its object gone, "unknown" is the likeliest answer


def test_stored_form_is_json_and_round_trips() -> None:
    comb = fit_combiner(_models())
    stats = json.loads(json.dumps(comb.to_stats()))
    back = Combiner.from_stats(stats)
    x = np.random.default_rng(1).standard_normal((5, len(comb.feature_names)))
    np.testing.assert_allclose(back.probabilities(x), comb.probabilities(x))
    assert Combiner.from_stats({**stats, "version": COMBINER_VERSION + 1}) is None
    assert Combiner.from_stats({}) is None


def test_fit_is_deterministic() -> None:
    a, b = fit_combiner(_models(8, 8, seed=3)), fit_combiner(_models(8, 8, seed=3))
    assert a.model == "boosted" and len(a.trees) > 1
    assert fit_combiner(_models(seed=3)).model == "logistic"  # 24 right names: too few for trees
    assert a.intercept == b.intercept and a.platt == b.platt and a.accept == b.accept
    assert a.to_stats() == b.to_stats()
    x = np.random.default_rng(2).standard_normal((6, len(a.feature_names)))
    np.testing.assert_array_equal(a.probabilities(x), b.probabilities(x))


@pytest.mark.parametrize("model", ["boosted", "logistic"])
def test_stored_model_scores_as_scikit_learn(model: str) -> None:
    """The pickle-free form gives scikit-learn's own decision_function on the training rows."""
    from sklearn.ensemble import GradientBoostingClassifier
    from sklearn.linear_model import LogisticRegression

    from kinrec.recognize.combiner import BOOSTING, REGULARISATION

    m = _models(8, 8, seed=4)
    ev = EvidenceModel(m)
    x, y, groups = training_evidence(m, ev)
    comb = fit_rows(x, y, groups, ev, model=model)
    assert comb.model == model
    xs = (x - comb.mean) / comb.scale
    w = _group_weights(groups, comb.unknown_share)
    ref = (GradientBoostingClassifier(**BOOSTING, random_state=0) if model == "boosted"
           else LogisticRegression(C=REGULARISATION, max_iter=2000, random_state=0)).fit(xs, y, sample_weight=w)
    np.testing.assert_allclose(comb.logits(x), ref.decision_function(xs), rtol=1e-9, atol=1e-9)
    back = Combiner.from_stats(json.loads(json.dumps(comb.to_stats())))
    np.testing.assert_array_equal(back.logits(x), comb.logits(x))


def test_cross_fitted_score_never_sees_its_own_scene() -> None:
    """Flipping the labels of one scene's rows changes no cross-fitted score of those rows (their
    models never saw them), while the in-sample score of the full model does move."""
    rng = np.random.default_rng(0)
    scenes = np.repeat(np.arange(10), 30)
    x = np.column_stack([np.eye(10)[scenes], rng.standard_normal((len(scenes), 2))])
    y = (rng.random(len(scenes)) < np.where(scenes % 2 == 0, 0.8, 0.2))
    w = np.ones(len(y))
    flipped = y.copy()
    flipped[scenes == 3] = ~flipped[scenes == 3]
    for model in ("boosted", "logistic"):
        a = cross_fitted_scores(model, x, y, w, scenes)
        b = cross_fitted_scores(model, x, flipped, w, scenes)
        np.testing.assert_array_equal(a[scenes == 3], b[scenes == 3])
        assert not np.array_equal(a[scenes != 3], b[scenes != 3])  # other scenes' models did see it
    from sklearn.ensemble import GradientBoostingClassifier

    from kinrec.recognize.combiner import BOOSTING

    fit = [GradientBoostingClassifier(**BOOSTING, random_state=0).fit(x, t).decision_function(x)
           for t in (y, flipped)]
    assert not np.allclose(fit[0][scenes == 3], fit[1][scenes == 3])


def test_calibration_is_cross_fitted_and_keeps_the_order() -> None:
    """The default fit calibrates on cross-fitted scores (its note says over how many scene groups;
    version 2 calibrated on the model's own rows), and a larger score stays more probable."""
    m = _models(8, 8, seed=8)
    ev = EvidenceModel(m)
    x, y, groups = training_evidence(m, ev)
    scenes = _scene_of(m)[groups // 2]
    crossed = fit_rows(x, y, groups, ev, scenes=scenes)
    in_sample = fit_rows(x, y, groups, ev, scenes=scenes, cross_fit=False)
    assert "cross-fitted over 5 scene groups" in crossed.trained_on and "own training rows" in in_sample.trained_on
    assert crossed.platt != in_sample.platt and crossed.platt[0] > 0
    z = np.sort(crossed.logits(x))
    assert np.all(np.diff(crossed.calibrated(z)) >= 0)


def test_isotonic_calibration_is_stored_and_monotone() -> None:
    m = _models(seed=9)
    comb = fit_combiner(m, calibration="isotonic")
    assert comb.calibration == "isotonic" and len(comb.isotonic[0]) >= 2
    back = Combiner.from_stats(json.loads(json.dumps(comb.to_stats())))
    z = np.linspace(-10, 10, 50)
    np.testing.assert_array_equal(back.calibrated(z), comb.calibrated(z))
    assert np.all(np.diff(comb.calibrated(z)) >= 0) and comb.calibrated(z).min() >= 0
    with pytest.raises(ValueError, match="calibration"):
        fit_combiner(m, calibration="beta")


def _probabilities_of_held_out(comb: Combiner, m: ModelViews, known: bool) -> np.ndarray:
    """Each view's top probability against the other scenes, its own object kept or removed."""
    ev = EvidenceModel(m, comb.channels)
    scenes, out = np.asarray(m.sources), []
    for q in range(len(m.names)):
        allowed = scenes != scenes[q]
        if not known:
            allowed &= m.names != m.names[q]
        e = ev.evidence({k: m.descriptors[k][q] for k in ev.matrices}, m.sizes[q], allowed)
        out.append(comb.name_probabilities(e.features)[0].max())
    return np.array(out)


def test_known_objects_get_higher_probabilities_than_unknown_ones() -> None:
    m = _models(seed=5)
    comb = fit_combiner(m)
    known, unknown = _probabilities_of_held_out(comb, m, True), _probabilities_of_held_out(comb, m, False)
    assert known.mean() > unknown.mean() + 0.3
    assert np.mean(known >= comb.accept) >= 0.9 and np.mean(unknown >= comb.accept) <= 0.1


def test_unknown_share_is_the_prior_the_probabilities_assume() -> None:
    """Fewer expected strangers: a right name is more probable; the share is stored and reported."""
    m = _models(seed=6)
    rare, even = fit_combiner(m, unknown_share=0.05), fit_combiner(m, unknown_share=0.5)
    assert rare.unknown_share == 0.05 and "unknown share 0.05" in rare.trained_on
    assert Combiner.from_stats(json.loads(json.dumps(rare.to_stats()))).unknown_share == 0.05
    assert _probabilities_of_held_out(rare, m, True).mean() > _probabilities_of_held_out(even, m, True).mean()
    with pytest.raises(ValueError, match="unknown_share"):
        fit_combiner(m, unknown_share=1.0)


def test_group_weights_give_each_pass_its_share() -> None:
    groups = np.array([0, 0, 0, 1, 2, 3, 3])  # queries 0 and 1: known passes 0, 2; unknown 1, 3
    w = _group_weights(groups, 0.1)
    assert w.mean() == pytest.approx(1.0)
    unknown = groups % 2 == 1
    assert w[unknown].sum() / w.sum() == pytest.approx(0.1)
    assert w[groups == 0].sum() == pytest.approx(w[groups == 2].sum())  # a query counts once


def test_accept_maximises_weighted_f1() -> None:
    p = np.array([0.9, 0.8, 0.7, 0.4, 0.3])
    right = np.array([True, True, False, True, False])
    # cuts: 0.9 -> 2/(1+0+3)=.5, 0.8 -> 4/5=.8, 0.7 -> 4/6, 0.4 -> 6/7=.857, 0.3 -> 6/8
    assert _weighted_best_accept(p, right, np.ones(5), 3.0) == 0.4
    heavy_wrong = np.array([1, 1, 1, 1, 1.0])
    heavy_wrong[2] = 10.0  # a costly wrong answer at 0.7: stop above it
    assert _weighted_best_accept(p, right, heavy_wrong, 3.0) == 0.8


def test_top_candidate_keeps_its_calibrated_probability() -> None:
    """Look-alikes scoring high too do not take probability from the top name (version 1 divided
    by the sum and gave 0.9 / 2.6 here)."""
    comb = Combiner(channels=("vfh",), feature_names=("a",), mean=np.zeros(1), scale=np.ones(1),
                    coef=np.ones(1), intercept=0.0)
    z = np.log(np.array([0.9, 0.85, 0.85]) / (1 - np.array([0.9, 0.85, 0.85])))
    p, unknown = comb.name_probabilities(z[:, None])
    assert p[0] == pytest.approx(0.9) and p[1] == pytest.approx(p[2]) and unknown == pytest.approx(0.0)
    assert p[1] <= 0.85


def test_one_object_teaches_nothing() -> None:
    assert fit_combiner(_models(n_objects=1)) is None


@settings(max_examples=20, deadline=None)
@given(st.lists(st.floats(-50, 50), min_size=1, max_size=8))
def test_name_probabilities_are_a_distribution(z: list[float]) -> None:
    """Whatever the logits, P(names) and P(unknown) are non-negative and sum to 1."""
    comb = Combiner(channels=("vfh",), feature_names=("a",), mean=np.zeros(1), scale=np.ones(1),
                    coef=np.ones(1), intercept=0.0)
    p, u = comb.name_probabilities(np.array(z)[:, None])
    assert (p >= 0).all() and u >= 0 and p.sum() + u == pytest.approx(1.0)
