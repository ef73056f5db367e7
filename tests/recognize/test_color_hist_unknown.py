"""The ``color-hist`` unknown score: nearest-neighbour distance ratio (NNDR) and its open-set
calibration, on a small synthetic database of plain-coloured objects (real OpenCV histograms)."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from kinrec.errors import InputError
from kinrec.frame import Frame
from kinrec.recognize import make_recognizer
from kinrec.recognize.color_hist import (
    ColorHistConfig,
    ColorHistPipeline,
    calibrate_color_hist,
    keypoint_ranking,
    nearest_two_objects,
    nndr_score,
    open_set_threshold,
    view_scenes,
)
from kinrec.recognize.description import describe_points, describe_view
from kinrec.recognize.training import build_models

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "features"))
from image_views import milk_view  # noqa: E402

# four objects of distinct colours (RGB), each seen in three scenes under slightly different light
COLOURS = {"red": (200, 30, 30), "green": (40, 180, 50), "blue": (30, 60, 200), "yellow": (210, 200, 40)}


def _points(rng: np.random.Generator, n: int = 400) -> np.ndarray:
    """A 20 x 20 patch of points 1 cm apart on a slightly curved surface 1 m away: coarser than the
    description voxel, so a query keeps one colour per point."""
    u, v = np.meshgrid(np.arange(20) * 0.01, np.arange(20) * 0.01)
    z = 1.0 + 0.2 * (u - 0.1) ** 2 + 0.001 * rng.random(u.shape)
    return np.c_[u.ravel(), v.ravel(), z.ravel()][:n].astype(np.float32)


def _colors(rng: np.random.Generator, rgb, n: int = 400, noise: float = 12.0) -> np.ndarray:
    shift = rng.normal(0, 6, 3)  # the scene's light
    return np.clip(np.asarray(rgb) + shift + rng.normal(0, noise, (n, 3)), 0, 255).astype(np.uint8)


@pytest.fixture(scope="module")
def colour_db():
    rng = np.random.default_rng(0)
    records = []
    for scene in range(3):
        for k, (name, rgb) in enumerate(COLOURS.items()):
            frame = Frame(points=_points(rng), colors=_colors(rng, rgb))
            records.append(describe_view(frame, name=name, source=f"s{scene}.pcd#[{k}]"))
    return build_models(records)


def _query(rgb, seed: int, *mix):
    """A query object of colour ``rgb`` (and, when given, equal shares of the ``mix`` colours)."""
    rng = np.random.default_rng(seed)
    parts = [_colors(rng, c) for c in (rgb, *mix)]
    colors = np.concatenate([p[k::len(parts)] for k, p in enumerate(parts)])[:400]
    return describe_points(_points(rng), colors, keys=("hs_hist",))


def test_nearest_two_objects_and_nndr():
    names = np.array(["a", "a", "b", "c"])
    dist = np.array([[0.2, 0.1, 0.4, 0.5], [0.3, 0.6, 0.3, np.inf]])
    best, d1, d2 = nearest_two_objects(dist, names)
    assert best.tolist() == [1, 0] and d1.tolist() == [0.1, 0.3]
    assert d2.tolist() == [0.4, 0.3]  # the other *object*'s best view: a's second view does not count
    assert nndr_score(d1, d2).tolist() == pytest.approx([0.1 * 0.25, 0.3])  # a tie: ratio 1
    # one object only, or a perfect double match: the ratio is 1, the score the distance
    assert nndr_score(np.array([0.2, 0.0]), np.array([np.inf, 0.0])).tolist() == [0.2, 0.0]


def test_an_unknown_colour_is_rejected_a_known_one_accepted(colour_db):
    stats = calibrate_color_hist(colour_db)
    assert {"color_hist_bhattacharyya", "color_hist_correlation", "color_hist_bhattacharyya_nndr"} <= set(stats)
    assert "color_hist_correlation_nndr" not in stats  # calibrated when asked for (below)
    colour_db.stats.update(stats)
    rec = ColorHistPipeline(colour_db)
    assert rec.cfg.unknown == "nndr" and rec.threshold == stats["color_hist_bhattacharyya_nndr"]
    purple = (130, 40, 200)
    known, unknown = _query(COLOURS["green"], 1), _query(purple, 2)
    # a third red, a third yellow, a third purple: as near to red as to yellow (ratio ~ 1)
    between = _query(COLOURS["red"], 3, COLOURS["yellow"], purple)
    dets = rec.recognize([known, unknown, between])
    assert dets[0].name == "green"
    assert dets[1].name == "unknown"  # purple: far from every view
    hyps = dets[2].hypotheses
    assert {hyps[0].name, hyps[1].name} == {"red", "yellow"}
    assert hyps[0].distance / hyps[1].distance > 0.95
    assert dets[2].name == "unknown"  # rejected by the ratio ...
    old = ColorHistPipeline(colour_db, ColorHistConfig(unknown="distance"))
    assert old.threshold == stats["color_hist_bhattacharyya"]
    old_dets = old.recognize([known, unknown, between])
    assert [d.name for d in old_dets[:2]] == ["green", "unknown"]  # the old rule (closed-set distance)
    assert old_dets[2].name == hyps[0].name  # ... which the distance alone accepts
    # confidence follows the score the rule reads: the clear match above the ambiguous one
    assert dets[0].confidence > dets[2].confidence > dets[1].confidence
    assert 0.0 <= min(d.confidence for d in dets) and max(d.confidence for d in dets) <= 1.0
    corr = ColorHistPipeline(colour_db, ColorHistConfig(compare="correlation"))
    assert corr.threshold == open_set_threshold(colour_db.descriptors["hs_hist"], colour_db.names, "correlation",
                                                view_scenes(colour_db.sources), "nndr")
    assert corr.recognize([known])[0].name == "green" and corr.recognize([unknown])[0].name == "unknown"
    with pytest.raises(InputError, match=r"\[color_hist\] unknown"):
        ColorHistPipeline(colour_db, ColorHistConfig(unknown="lowe"))


def test_a_database_without_the_nndr_key_calibrates_it_at_load(colour_db):
    stats = calibrate_color_hist(colour_db)
    older = colour_db
    saved = dict(older.stats)
    try:
        older.stats.pop("color_hist_bhattacharyya_nndr", None)
        assert ColorHistPipeline(older).threshold == stats["color_hist_bhattacharyya_nndr"]
    finally:
        older.stats.clear()
        older.stats.update(saved)


def test_open_set_calibration_is_deterministic_and_separates(colour_db):
    h, names = colour_db.descriptors["hs_hist"], colour_db.names
    scenes = view_scenes(colour_db.sources)
    t = open_set_threshold(h, names, "bhattacharyya", scenes, "nndr")
    assert t == open_set_threshold(h, names, "bhattacharyya", scenes, "nndr")  # same database, same value
    order = np.random.default_rng(1).permutation(len(names))  # and whatever the view order
    assert t == pytest.approx(open_set_threshold(h[order], names[order], "bhattacharyya", scenes[order], "nndr"))
    # every known query (its object in another scene) is under it, every unknown one above
    from kinrec.features import compare_hist_many

    d = np.stack([compare_hist_many(q, h, "bhattacharyya") for q in h])
    same_scene = scenes[:, None] == scenes[None, :]
    _, k1, k2 = nearest_two_objects(np.where(same_scene, np.inf, d), names)
    _, u1, u2 = nearest_two_objects(np.where(same_scene | (names[:, None] == names[None, :]), np.inf, d), names)
    assert nndr_score(k1, k2).max() <= t < nndr_score(u1, u2).min()
    with pytest.raises(ValueError, match="score"):
        open_set_threshold(h, names, "bhattacharyya", scenes, "ratio")


def test_keypoint_ranking_lets_inliers_overrule_a_slightly_nearer_colour():
    dist = np.array([0.30, 0.32, 0.60])
    inliers = np.array([0, 20, 0])
    assert keypoint_ranking(dist, inliers, 0.0).argmin() == 0  # colours alone
    ranked = keypoint_ranking(dist, inliers, 0.1)
    assert ranked.argmin() == 1 and ranked[1] == pytest.approx(0.32 - 0.1 * np.log(21))
    assert ranked[0] == 0.30 and ranked[2] == 0.60  # views without inliers keep their distance


def test_keypoints_option_on_the_real_scene(models, scene):
    # ORB inliers re-rank the views: the milk carton (textured) is still named, the bottles are not
    result = make_recognizer("color-hist", models, ColorHistConfig(keypoints="orb")).recognize(scene)
    milk = max(result.detections, key=lambda d: (d.mask & milk_view().mask).sum())
    assert milk.name == "milk"
    assert all(d.name == "unknown" for d in result.detections if d is not milk)
    without = dataclasses.replace(models, descriptors={k: v for k, v in models.descriptors.items() if k != "orb"})
    with pytest.raises(InputError, match="no orb keypoints"):
        ColorHistPipeline(without, ColorHistConfig(keypoints="orb"))
    with pytest.raises(InputError, match="keypoints must be"):
        ColorHistPipeline(models, ColorHistConfig(keypoints="surf"))
    for weight in (-0.1, float("nan")):
        with pytest.raises(InputError, match="keypoint_weight must be"):
            ColorHistPipeline(models, ColorHistConfig(keypoints="orb", keypoint_weight=weight))
