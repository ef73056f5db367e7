"""End to end with a fake recogniser: splits run, records are right, and report.json's summary
matches an independent recomputation from its own per-detection records."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from evaluate_fakes import COLORS, fake_recognition, make_scene_dataset, make_view_dataset
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.errors import InputError
from kinrec.evaluate.report import summarize, write_report
from kinrec.evaluate.runner import EvalOptions
from kinrec.evaluate.runner import evaluate_dataset as _evaluate_dataset
from kinrec.evaluate.splits import Split

RED, GREEN, BLUE = COLORS["red_box"], COLORS["green_can"], COLORS["blue_mug"]
SCENES = {
    "s0": [("red_box", RED, 0.7), ("blue_mug", BLUE, 0.95)],
    "s1": [("red_box", RED, 1.2), ("green_can", GREEN, 0.9)],
    "s2": [("blue_mug", BLUE, 0.7), ("grey_a", (120, 120, 120), 1.0)],
    "s3": [("grey_b", (126, 126, 126), 0.9), ("green_can", GREEN, 1.3)],
    "s4": [("red_box", RED, 0.9), ("lonely", (250, 250, 0), 0.9)],
    "s5": [("grey_a", (128, 128, 128), 0.8), ("grey_b", (135, 135, 135), 1.0)],
}


def evaluate_dataset(dataset, **kwargs):
    """The runner with the fake recogniser passed in (its ``recognition`` parameter)."""
    return _evaluate_dataset(dataset, recognition=fake_recognition(), **kwargs)


def recompute(report: dict) -> dict:
    """P/R/F1/accuracy from report.json's records, in plain Python (the reference protocol)."""
    dets, gts = report["detections"], report["ground_truth"]
    tp = sum(1 for d in dets if d["predicted"] != "unknown" and d["truth"] is not None and d["truth_known"]
             and d["predicted"] == d["truth"])
    named = sum(1 for d in dets if d["predicted"] != "unknown")
    n_known = sum(1 for g in gts if g["known"])
    p = tp / named if named else None
    r = tp / n_known if n_known else None
    f1 = 2 * tp / (named + n_known) if named + n_known else None
    if report["kind"] == "views":
        right = sum(1 for g in gts if (g["correct"] if g["known"] else g["predicted"] == "unknown"))
        acc = right / len(gts) if gts else None
    else:
        matched_known = [d for d in dets if d["truth"] is not None and d["truth_known"]]
        acc = (sum(d["predicted"] == d["truth"] for d in matched_known) / len(matched_known)
               if matched_known else None)
    return {"precision": p, "recall": r, "f1": f1, "accuracy": acc}


def _same(a, b):
    return (a is None and b is None) or (a is not None and b is not None and a == pytest.approx(b, abs=1e-6))


@pytest.fixture
def scenes(tmp_path):
    return make_scene_dataset(tmp_path, SCENES)


def test_leave_one_scene_out(scenes, tmp_path):
    run = evaluate_dataset(scenes, options=EvalOptions(split=Split("leave-one-scene-out")))
    assert run.kind == "scenes" and run.n_folds == 6 and run.n_frames == 6
    assert run.groundtruth == tmp_path / "groundtruth_scenes.json"
    assert run.n_train_views == [10] * 6  # 12 objects, the held-out scene's 2 never train
    report = write_report(run, tmp_path / "out")
    s, idn = report["summary"], report["identity"]
    # hand count: 11 known objects (lonely is only in s4), 3 greys named wrong, lonely rejected
    assert (idn["n_known_gt"], idn["tp"], idn["fp"], idn["fn"]) == (11, 8, 3, 3)
    assert idn["fp_breakdown"] == {"unmatched": 0, "on_known_object": 3, "on_unknown_object": 0}
    assert idn["fn_breakdown"] == {"not_segmented": 0, "reported_unknown": 0, "wrong_name": 3}
    assert report["unknown"]["n_unknown_gt"] == 1 and report["unknown"]["rejected"] == 1
    assert report["segmentation"]["f1"] == 1.0 and report["segmentation"]["mean_iou"] == 1.0
    lonely = [d for d in report["detections"] if d["scene"] == "s4" and d["predicted"] == "unknown"]
    assert len(lonely) == 1 and lonely[0]["truth"] == "lonely" and lonely[0]["truth_known"] is False
    for key, value in recompute(report).items():
        assert _same(s[key], value), key
    assert s["precision"] == pytest.approx(8 / 11) and s["accuracy"] == pytest.approx(8 / 11)
    # negatives: 3 wrong greys (accepted) and lonely (rejected); positives all accepted
    assert 0 < s["auc"] <= 1 and s["tnr"] == 0.25 and s["tpr"] == 1.0
    assert sum(b["n_gt"] for b in report["distance_bins"]) == 12
    conf = report["confusion"]
    m = np.array(conf["matrix"])
    assert m.sum() == 12 and m[conf["rows"].index("grey_a"), conf["cols"].index("grey_b")] == 2
    assert m[conf["rows"].index("unknown"), conf["cols"].index("unknown")] == 1
    assert set(report["by_visibility"]) == {"full", "partial"}
    on_disk = json.loads((tmp_path / "out" / "report.json").read_text())
    assert on_disk["summary"] == s
    for name in ("report.md", "roc.png", "pr.png", "confusion.png", "distance_bins.png", "timing.png"):
        assert (tmp_path / "out" / name).stat().st_size > 500
    md = (tmp_path / "out" / "report.md").read_text()
    assert "## Identity" in md and "## By object distance" in md and "| grey_a |" in md


def test_gt_masks_and_unknown_names(scenes):
    run = evaluate_dataset(scenes, options=EvalOptions(split=Split("leave-one-scene-out"), gt_masks=True,
                                                       unknown=frozenset({"red_box"})))
    report = summarize(run)
    reds = [d for d in report["detections"] if d["truth"] == "red_box"]
    assert len(reds) == 3 and not any(d["truth_known"] for d in reds)
    assert all(d["criterion"] == "mask" and d["iou"] == 1.0 for d in report["detections"])
    assert report["identity"]["n_known_gt"] == 8
    for key, value in recompute(report).items():
        assert _same(report["summary"][key], value), key


class _Models(list):
    """Fake database: ViewRecords with the ``names`` array the runner reads."""

    @property
    def names(self):
        return np.array([r.name for r in self])


def _record(name, color):
    from kinrec.db.views import ViewRecord

    return ViewRecord(name, name, "", {"rgb": np.array(color, np.float32)}, np.zeros((1, 3)), np.zeros(3),
                      np.zeros(3), 1)


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_database_without_split(scenes, n_jobs):
    models = _Models([_record("red_box", RED)])
    run = evaluate_dataset(scenes, models=models, options=EvalOptions(n_jobs=n_jobs))
    report = summarize(run)
    assert report["n_folds"] == 1 and report["identity"]["n_known_gt"] == 3
    assert report["identity"]["tp"] == 3
    assert [d["scene"] for d in report["detections"]] == [f"s{i}" for i in range(6) for _ in range(2)]


def test_vote_over_a_sequence(tmp_path):
    pinkish = (200, 70, 70)  # nearer the pink model than the red one
    folder = make_scene_dataset(tmp_path, {"f0": [("red_box", RED, 0.8)], "f1": [("red_box", pinkish, 0.8)],
                                           "f2": [("red_box", RED, 0.8)]})
    models = _Models([_record("red_box", RED), _record("pink_box", (200, 80, 80))])
    alone = summarize(evaluate_dataset(folder, models=models, options=EvalOptions()))
    assert [d["predicted"] for d in alone["detections"]] == ["red_box", "pink_box", "red_box"]
    voted = summarize(evaluate_dataset(folder, models=models, options=EvalOptions(vote=3)))
    assert [d["predicted"] for d in voted["detections"]] == ["red_box"] * 3  # the tie goes to confidence
    assert voted["vote"] == 3 and voted["identity"]["tp"] == 3


def test_missing_groundtruth_and_database(tmp_path):
    folder = make_scene_dataset(tmp_path, {"s0": [("red_box", RED, 0.8)]})
    (tmp_path / "groundtruth_scenes.json").unlink()
    with pytest.raises(InputError, match="no ground truth"):
        evaluate_dataset(folder, options=EvalOptions(split=Split("leave-one-scene-out")))
    with pytest.raises(InputError, match="--db"):
        evaluate_dataset(folder, options=EvalOptions())


VIEWS = {"a": [RED, RED, RED, RED, (40, 190, 40)], "b": [GREEN, GREEN, GREEN, GREEN], "c": [BLUE, BLUE, BLUE]}


@pytest.fixture
def views(tmp_path):
    return make_view_dataset(tmp_path / "views", VIEWS)


def test_even_odd_views(views):
    run = evaluate_dataset(views, options=EvalOptions(split=Split("even-odd")))
    assert run.kind == "views" and run.n_frames == 2 + 2 + 1
    assert any("zzz_broken" in n for n in run.notes)  # skipped with a note, *_vfh.pcd never read
    report = summarize(run)
    s = report["summary"]
    assert s["accuracy"] == 1.0 and s["f1"] == 1.0
    assert s["auc"] is None  # every candidate is right: no negative, the ROC is undefined
    for key, value in recompute(report).items():
        assert _same(s[key], value), key


def test_views_unknown_and_kfold(views):
    run = evaluate_dataset(views, options=EvalOptions(split=Split("even-odd"), unknown=frozenset({"c"})))
    report = summarize(run)
    c = [g for g in report["ground_truth"] if g["name"] == "c"]
    assert len(c) == 1 and not c[0]["known"] and c[0]["predicted"] == "unknown"
    assert report["summary"]["accuracy"] == 1.0 and report["unknown"]["true_rejection_rate"] == 1.0
    run = evaluate_dataset(views, options=EvalOptions(split=Split("kfold", 2)))
    report = summarize(run)
    assert report["summary"]["n_gt"] == 12  # every view tested once
    # a#4 is green: tested in fold 0 against b's green views it is named b, the only error
    assert report["summary"]["accuracy"] == pytest.approx(11 / 12)
    for key, value in recompute(report).items():
        assert _same(report["summary"][key], value), key
    with pytest.raises(InputError, match="not in the dataset"):
        evaluate_dataset(views, options=EvalOptions(split=Split("even-odd"), unknown=frozenset({"zz"})))


def test_parallel_folds_match_serial(scenes):
    serial = summarize(evaluate_dataset(scenes, options=EvalOptions(split=Split("leave-one-scene-out"))))
    parallel = summarize(evaluate_dataset(scenes, options=EvalOptions(split=Split("leave-one-scene-out"),
                                                                      n_jobs=2)))
    strip = (lambda recs: [{k: v for k, v in r.items() if k != "ms"} for r in recs])
    assert strip(parallel["detections"]) == strip(serial["detections"])
    assert parallel["identity"] == serial["identity"]


def test_bad_split_or_unknown_fail_before_loading(scenes, views):
    with pytest.raises(InputError, match="view datasets"):
        evaluate_dataset(scenes, options=EvalOptions(split=Split("even-odd")))
    with pytest.raises(InputError, match="not in the ground truth"):
        evaluate_dataset(scenes, options=EvalOptions(split=Split("leave-one-scene-out"),
                                                     unknown=frozenset({"nobody"})))
    with pytest.raises(InputError, match="scene datasets"):
        evaluate_dataset(views, options=EvalOptions(split=Split("leave-one-scene-out")))


NAMES = ["a", "b", "c", "unknown"]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(NAMES[:3]), st.booleans(), st.booleans(), st.sampled_from(NAMES),
                          st.floats(0, 1)), max_size=25),
       st.lists(st.tuples(st.sampled_from(NAMES), st.floats(0, 1)), max_size=6),
       st.sampled_from(["scenes", "views"]))
def test_summary_equals_recomputation_for_any_records(objects, strays, kind):
    """objects: (name, known, matched, predicted, confidence); strays: unmatched detections."""
    from kinrec.evaluate.runner import EvaluationRun
    from kinrec.evaluate.scoring import DetectionRecord, TruthRecord

    dets, truths = [], []
    for name, known, matched, pred, conf in objects:
        if matched:
            dets.append(DetectionRecord(
                scene="s", fold="", index=len(dets), truth=name, truth_known=known, truth_category="",
                visibility="full", predicted=pred, category="", candidate=pred,
                correct=known and pred == name, candidate_correct=known and pred == name, confidence=conf,
                distance=10 * (1 - conf), distance_m=0.9, matched=True, iou=0.8, criterion="mask",
                n_points=10))
        truths.append(TruthRecord(scene="s", fold="", name=name, category="", visibility="full", support="",
                                  known=known, listed_unknown=False, distance_m=0.9, n_points=10,
                                  detection=len(dets) - 1 if matched else None,
                                  predicted=pred if matched else "missed",
                                  correct=matched and known and pred == name, iou=0.8 if matched else None))
    for pred, conf in strays:
        dets.append(DetectionRecord(
            scene="s", fold="", index=len(dets), truth=None, truth_known=False, truth_category="",
            visibility="", predicted=pred, category="", candidate=pred, correct=False,
            candidate_correct=False, confidence=conf, distance=5.0, distance_m=0.7, matched=False, iou=None,
            criterion="", n_points=5))
    run = EvaluationRun(kind=kind, dataset=Path("d"), method="vfh", split="x", groundtruth=None,
                        detections=dets, truths=truths, frame_ms=[{"total": 1.0}], n_frames=1,
                        model_names=["a", "b", "c"])
    report = summarize(run)
    for key, value in recompute(report).items():
        assert _same(report["summary"][key], value), key
    json.dumps(report, allow_nan=False)  # always valid JSON
