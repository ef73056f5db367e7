"""Figures and report files of an evaluation: ``report.json`` (summary + every per-detection record),
``report.md`` (the papers' tables), PNG plots (``kinrec.evaluate.plots``) and a BOP pose CSV.

Field names mirror the PCL 1.13 reference (``../shared/reference/anchor_scenes_learn_loso.json``:
``identity``, ``accuracy_given_segmentation``, ``unknown``, ``segmentation``, ``by_visibility``) so
the figures compare side by side.

Summary figures:
- ``precision``, ``recall``, ``f1``: identity scores (``metrics.identity_scores``), micro-averaged
  over every detection of every fold; ``macro_*`` the unweighted means over classes.
- ``accuracy``: view datasets: test views named right (unknown objects as ``unknown``) / test views;
  scene datasets: correctly named / known objects matched by a detection (the reference's
  ``accuracy_given_segmentation``).
- ``auc``: ROC AUC of the detection confidence for "the best candidate is the right name"
  (positives) against everything else; ``tpr``/``tnr`` the rates at the recogniser's own decision
  (accepted = not ``unknown``). ``auc_known`` (when the test holds unknown objects): known-vs-unknown
  AUC of the detection confidence (the recogniser's own score); ``auc_known_distance`` the same with
  score = minus the descriptor distance, the reference's (PCL's only score).
- ``ap``: average precision of the confidence ranking, recall over every known object.
"""

from __future__ import annotations

import csv
import json
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from kinrec.evaluate import metrics as M
from kinrec.evaluate.calibration import reliability
from kinrec.evaluate.pose import POSE_RECALL_FRACTION
from kinrec.evaluate.runner import EvaluationRun
from kinrec.evaluate.scoring import DetectionRecord, TruthRecord, _clean


def _identity(dets: list[DetectionRecord], n_known_gt: int) -> dict[str, Any]:
    return M.identity_scores([d.truth for d in dets], [d.predicted for d in dets],
                             [d.truth_known for d in dets], n_known_gt)


def _segmentation(dets: list[DetectionRecord], truths: list[TruthRecord]) -> dict[str, Any]:
    tp = sum(d.matched for d in dets)
    p, r, f1 = M.precision_recall_f1(tp, len(dets) - tp, len(truths) - tp)
    ious = [d.iou for d in dets if d.matched and d.iou is not None]
    return {"n_gt": len(truths), "n_pred": len(dets), "tp": tp, "precision": p, "recall": r, "f1": f1,
            "mean_iou": float(np.mean(ious)) if ious else float("nan")}


def _unknown_block(dets: list[DetectionRecord], truths: list[TruthRecord]) -> dict[str, Any]:
    matched_unknown = [d for d in dets if d.matched and not d.truth_known]
    matched_known = [d for d in dets if d.matched and d.truth_known]
    unmatched = [d for d in dets if not d.matched]
    rejected = sum(d.predicted == M.UNKNOWN for d in matched_unknown)
    known_unknown = sum(d.predicted == M.UNKNOWN for d in matched_known)
    return {
        "n_unknown_gt": sum(not t.known for t in truths),
        "matched_unknown_gt": len(matched_unknown), "rejected": rejected,
        "true_rejection_rate": M._ratio(rejected, len(matched_unknown)),
        "matched_known_gt": len(matched_known), "known_reported_unknown": known_unknown,
        "false_rejection_rate": M._ratio(known_unknown, len(matched_known)),
        "unmatched_detections": len(unmatched),
        "unmatched_reported_unknown": sum(d.predicted == M.UNKNOWN for d in unmatched),
    }


def _accuracy_given_segmentation(dets: list[DetectionRecord]) -> dict[str, Any]:
    matched_known = [d for d in dets if d.matched and d.truth_known]
    correct = sum(d.correct for d in matched_known)
    return {"matched_known_gt": len(matched_known), "correct": correct,
            "accuracy": M._ratio(correct, len(matched_known))}


def _by_visibility(dets: list[DetectionRecord], truths: list[TruthRecord]) -> dict[str, Any]:
    out = {}
    levels = [v for v in (*("full", "partial", "heavy"), "") if any(t.visibility == v for t in truths)]
    for vis in levels:
        ts = [t for t in truths if t.visibility == vis]
        ds = [d for d in dets if d.matched and d.visibility == vis]
        known_ts = [t for t in ts if t.known]
        tp = sum(t.correct for t in known_ts)
        named_matched = [d for d in ds if d.predicted != M.UNKNOWN]
        fp_matched = sum(not d.correct for d in named_matched)
        mk = [d for d in ds if d.truth_known]
        mu = [d for d in ds if not d.truth_known]
        out[vis or "unspecified"] = {
            "n_gt": len(ts), "n_known_gt": len(known_ts), "n_unknown_gt": len(ts) - len(known_ts),
            "segmented": len(ds), "segmentation_recall": M._ratio(len(ds), len(ts)),
            "tp": tp, "fn": len(known_ts) - tp, "recall": M._ratio(tp, len(known_ts)),
            "fp_matched": fp_matched, "precision_matched": M._ratio(tp, tp + fp_matched),
            "accuracy_given_segmentation": M._ratio(sum(d.correct for d in mk), len(mk)),
            "matched_unknown_gt": len(mu),
            "true_rejection_rate": M._ratio(sum(d.predicted == M.UNKNOWN for d in mu), len(mu)),
            "matched_known_gt": len(mk),
            "false_rejection_rate": M._ratio(sum(d.predicted == M.UNKNOWN for d in mk), len(mk)),
        }
    return out


def _distance_bins(dets: list[DetectionRecord], truths: list[TruthRecord],
                   bins: tuple[tuple[float, float], ...]) -> list[dict[str, Any]]:
    t_bin = M.distance_bin([t.distance_m for t in truths], bins)
    d_bin = M.distance_bin([d.distance_m for d in dets], bins)
    rows = []
    for b, (lo, hi) in [*enumerate(bins), (-1, (float("nan"), float("nan")))]:
        ts = [t for t, k in zip(truths, t_bin) if k == b]
        ds = [d for d, k in zip(dets, d_bin) if k == b]
        if b == -1 and not ts and not ds:
            continue
        known_ts = [t for t in ts if t.known]
        tp_gt = sum(t.correct for t in known_ts)
        named = [d for d in ds if d.predicted != M.UNKNOWN]
        tp = sum(d.correct for d in named)
        p, r = M._ratio(tp, len(named)), M._ratio(tp_gt, len(known_ts))
        f1 = 2 * p * r / (p + r) if np.isfinite(p) and np.isfinite(r) and p + r > 0 else (
            0.0 if np.isfinite(p) and np.isfinite(r) else float("nan"))
        rows.append({"bin": f"{lo:.2f}-{hi:.2f}" if b >= 0 else "outside", "lo_m": lo, "hi_m": hi,
                     "n_gt": len(ts), "n_known_gt": len(known_ts), "tp": tp_gt, "recall": r,
                     "n_detections": len(ds), "n_named": len(named), "precision": p, "f1": f1,
                     "segmented": sum(t.detection is not None for t in ts)})
    return rows


def _confusion(dets: list[DetectionRecord], truths: list[TruthRecord], model_names: list[str]
               ) -> dict[str, Any]:
    """Rows: known names, ``unknown`` (objects the models do not know), ``(no object)``; columns:
    known names, ``unknown`` (rejected), ``missed`` (no detection matched the object)."""
    predicted_names = {d.predicted for d in dets} - {M.UNKNOWN}
    names = sorted(set(model_names) | {t.name for t in truths if t.known} | predicted_names)
    rows = [*names, M.UNKNOWN, M.NO_OBJECT]
    cols = [*names, M.UNKNOWN, M.MISSED]
    t_lab = [(d.truth if d.truth_known else M.UNKNOWN) if d.matched else M.NO_OBJECT for d in dets]
    p_lab = [d.predicted for d in dets]
    for t in truths:
        if t.detection is None:
            t_lab.append(t.name if t.known else M.UNKNOWN)
            p_lab.append(M.MISSED)
    matrix = M.confusion_matrix(t_lab, p_lab, rows, cols)
    return {"rows": rows, "cols": cols, "matrix": matrix.tolist()}


def _timing(run: EvaluationRun) -> dict[str, Any]:
    stages: list[str] = []
    for f in run.frame_ms:
        for k in f:
            if k not in stages:
                stages.append(k)
    out = {k: M.timing_statistics([f[k] for f in run.frame_ms if k in f]) for k in stages}
    if run.train_ms:
        out["train_view"] = M.timing_statistics(run.train_ms)
    return out


def _poses(dets: list[DetectionRecord]) -> dict[str, Any] | None:
    with_err = [d for d in dets if d.rotation_error_deg is not None]
    if not with_err:
        return None
    re = np.array([d.rotation_error_deg for d in with_err])
    te = np.array([d.translation_error_m for d in with_err])
    return {"n": len(with_err),
            "rotation_error_deg": {"mean": float(re.mean()), "median": float(np.median(re)),
                                   "max": float(re.max())},
            "translation_error_m": {"mean": float(te.mean()), "median": float(np.median(te)),
                                    "max": float(te.max())},
            "correct_name_n": sum(d.correct for d in with_err)}


def _pose_recall(dets: list[DetectionRecord], n_known_gt: int) -> dict[str, Any] | None:
    """ADD-S / ADD of correctly named objects with a ground-truth pose (``kinrec.evaluate.pose``):
    pose recall = share with ADD-S < 10 % of the diameter, a detection without a model pose a miss;
    ``recall_of_known_gt`` the same count over every known ground-truth object."""
    scored = [d for d in dets if d.diameter_m is not None]
    if not scored:
        return None
    with_pose = [d for d in scored if d.adds_m is not None]
    rel_s = np.array([d.adds_m / d.diameter_m for d in with_pose])
    rel = np.array([d.add_m / d.diameter_m for d in with_pose])
    correct = int((rel_s < POSE_RECALL_FRACTION).sum())
    per_class: dict[str, Any] = {}
    for name in sorted({d.truth for d in scored if d.truth is not None}):
        mine = [d for d in scored if d.truth == name]
        ok = sum(d.adds_m is not None and d.adds_m < POSE_RECALL_FRACTION * d.diameter_m for d in mine)
        per_class[name] = {"n": len(mine), "correct": ok, "recall": M._ratio(ok, len(mine)),
                           "diameter_m": mine[0].diameter_m}
    return {"criterion": f"ADD-S < {POSE_RECALL_FRACTION:g} x model diameter (model points and diameter "
                         "from the posed training views)",
            "n": len(scored), "n_estimated": len(with_pose), "correct": correct,
            "recall": M._ratio(correct, len(scored)), "recall_of_known_gt": M._ratio(correct, n_known_gt),
            "adds_rel_median": float(np.median(rel_s)) if len(rel_s) else None,
            "add_rel_median": float(np.median(rel)) if len(rel) else None,
            "add_recall": M._ratio(int((rel < POSE_RECALL_FRACTION).sum()), len(scored)),
            **_bop_recalls(scored),
            "per_class": per_class}


# BOP 2019's thresholds (Hodan et al., ECCV 2020 workshops): MSSD 0.05-0.50 of the diameter, MSPD 5-50 px
# (for 640-px-wide images, r = 1).
MSSD_FRACTIONS = tuple(np.arange(0.05, 0.51, 0.05))
MSPD_PIXELS = tuple(np.arange(5.0, 51.0, 5.0))


def _bop_recalls(scored: list[DetectionRecord]) -> dict[str, Any]:
    """BOP's average recalls: AR_MSSD and AR_MSPD, the recall (a detection without a model pose a
    miss) averaged over the thresholds; None where no error of that kind was computed."""
    out: dict[str, Any] = {}
    mssd = [d.mssd_m / d.diameter_m if d.mssd_m is not None else np.inf for d in scored]
    if any(d.mssd_m is not None for d in scored):
        out["ar_mssd"] = float(np.mean([np.mean(np.array(mssd) < t) for t in MSSD_FRACTIONS]))
        out["mssd_rel_median"] = float(np.median([x for x in mssd if np.isfinite(x)]))
    if any(d.mspd_px is not None for d in scored):
        mspd = np.array([d.mspd_px if d.mspd_px is not None else np.inf for d in scored])
        out["ar_mspd"] = float(np.mean([np.mean(mspd < t) for t in MSPD_PIXELS]))
        out["mspd_px_median"] = float(np.median(mspd[np.isfinite(mspd)]))
    return out


def summarize(run: EvaluationRun, *, bins: tuple[tuple[float, float], ...] = M.DISTANCE_BINS
              ) -> dict[str, Any]:
    """Every figure of the report as a JSON-ready dict (NaN -> null), records included."""
    dets, truths = run.detections, run.truths
    n_known_gt = sum(t.known for t in truths)
    identity = _identity(dets, n_known_gt)
    per_class = M.per_class_scores([d.truth for d in dets], [d.predicted for d in dets],
                                   [d.truth_known for d in dets], [t.name for t in truths if t.known])
    macro = {k: M.macro_average(per_class, k) for k in ("precision", "recall", "f1")}
    identity["macro_f1"] = macro["f1"]
    ags = _accuracy_given_segmentation(dets)
    if run.kind == "views":
        accuracy = M.accuracy([t.name for t in truths], [t.predicted for t in truths],
                              [t.known for t in truths])
    else:
        accuracy = ags["accuracy"]
    scores = [d.confidence for d in dets]
    positive = [d.candidate_correct for d in dets]
    fpr, tpr, thr = M.roc_curve(scores, positive)
    auc = M.auc(fpr, tpr)
    op_tpr, op_tnr = M.rates_at_operating_point([d.predicted != M.UNKNOWN for d in dets], positive)
    pr_p, pr_r, pr_t = M.precision_recall_curve(scores, positive, n_known_gt)
    ap = M.average_precision(pr_p, pr_r)
    roc_known = None
    matched = [d for d in dets if d.matched and d.distance is not None]
    if any(d.truth_known for d in matched) and any(not d.truth_known for d in matched):
        kf, kt, kthr = M.roc_curve([d.confidence for d in matched], [d.truth_known for d in matched])
        df, dt, _ = M.roc_curve([-d.distance for d in matched], [d.truth_known for d in matched])
        roc_known = {"positive": "the object is known (matched detections)", "score": "confidence",
                     "fpr": kf, "tpr": kt, "thresholds": kthr, "auc": M.auc(kf, kt),
                     "auc_distance": M.auc(df, dt)}
    with_dist = [d for d in dets if d.distance is not None]
    dist_stats = M.distance_statistics([d.distance for d in with_dist],
                                       [d.candidate_correct for d in with_dist])
    dist_stats["best_f1_threshold"] = M.best_f1_threshold(
        [d.distance if d.distance is not None else np.inf for d in dets],
        [d.candidate_correct for d in dets], n_known_gt)
    timing = _timing(run)
    total = timing.get("total", {})
    pose_recall = _pose_recall(dets, n_known_gt)
    calibration = reliability(scores, positive)
    summary = {
        "precision": identity["precision"], "recall": identity["recall"], "f1": identity["f1"],
        "accuracy": accuracy, "auc": auc, "ap": ap, "tpr": op_tpr, "tnr": op_tnr,
        "macro_precision": macro["precision"], "macro_recall": macro["recall"], "macro_f1": macro["f1"],
        "auc_known": None if roc_known is None else roc_known["auc"],
        "auc_known_distance": None if roc_known is None else roc_known["auc_distance"],
        "tp": identity["tp"], "fp": identity["fp"], "fn": identity["fn"],
        "n_detections": len(dets), "n_known_gt": n_known_gt, "n_gt": len(truths), "n_frames": run.n_frames,
        "ms_per_frame": total.get("mean"), "ms_per_frame_median": total.get("median"),
        "fps": total.get("fps"), "wall_s": run.wall_s, "ece": calibration["ece"],
    }
    if pose_recall is not None:
        summary["pose_recall"] = pose_recall["recall"]
        summary["adds_rel_median"] = pose_recall["adds_rel_median"]
        for key in ("ar_mssd", "ar_mspd"):
            if key in pose_recall:
                summary[key] = pose_recall[key]
    report: dict[str, Any] = {
        "kinrec_report": 1,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "dataset": str(run.dataset), "kind": run.kind, "method": run.method, "split": run.split,
        "groundtruth": None if run.groundtruth is None else str(run.groundtruth),
        "gt_masks": run.gt_masks, "unknown_objects": run.unknown, "vote": run.vote,
        "n_folds": run.n_folds,
        "n_train_views": ({"mean": float(np.mean(run.n_train_views)), "min": int(min(run.n_train_views)),
                           "max": int(max(run.n_train_views))} if run.n_train_views else None),
        "models": run.model_names,
        "summary": summary,
        "identity": identity,
        "accuracy_given_segmentation": ags,
        "unknown": _unknown_block(dets, truths),
    }
    if run.kind == "scenes":
        report["segmentation"] = _segmentation(dets, truths)
        report["by_visibility"] = _by_visibility(dets, truths)
    report.update({
        "per_class": per_class,
        "confusion": _confusion(dets, truths, run.model_names),
        "distance_bins": _distance_bins(dets, truths, bins),
        "roc": {"positive": "the best candidate names the object rightly", "score": "confidence",
                "fpr": fpr, "tpr": tpr, "thresholds": thr, "auc": auc,
                "operating_point": {"tpr": op_tpr, "tnr": op_tnr}},
        "roc_known": roc_known,
        "calibration": calibration,
        "pr": {"precision": pr_p, "recall": pr_r, "thresholds": pr_t, "ap": ap},
        "descriptor_distance": dist_stats,
        "timing_ms": timing,
        "poses": _poses(dets),
        "pose_recall": pose_recall,
        "notes": run.notes,
        "detections": [d.to_json() for d in dets],
        "ground_truth": [t.to_json() for t in truths],
    })
    return _clean(report)


# ---------------------------------------------------------------------------------------------------
# Files


def format_figure(x: Any, digits: int = 3) -> str:
    """A figure for a table: floats to ``digits`` places, None as an en dash."""
    if x is None:
        return "–"
    if isinstance(x, float):
        return f"{x:.{digits}f}"
    return str(x)


def _table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(format_figure(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def report_markdown(report: dict[str, Any], plots: list[str] | None = None) -> str:
    """``report.md``: the papers' tables from a ``summarize`` dict."""
    s, idn = report["summary"], report["identity"]
    out = [f"# kinrec evaluate: {Path(report['dataset']).name}", "",
           f"Dataset `{report['dataset']}` ({report['kind']}), method `{report['method']}`, split "
           f"`{report['split'] or 'database'}`, {report['n_folds']} fold(s), {s['n_frames']} test frame(s)"
           + (", ground-truth masks" if report.get("gt_masks") else "")
           + (f", unknown objects: {', '.join(report['unknown_objects'])}"
              if report["unknown_objects"] else "")
           + f". Created {report['created']}.", "",
           "## Summary", "",
           _table(["precision", "recall", "F1", "accuracy", "AUC", "AP", "macro F1", "TPR", "TNR"],
                  [[s["precision"], s["recall"], s["f1"], s["accuracy"], s["auc"], s["ap"], s["macro_f1"],
                    s["tpr"], s["tnr"]]]), "",
           "## Identity (reference protocol: TP matched and correctly named, FP named and unmatched "
           "or wrong, FN known object not correctly named)", "",
           _table(["known GT", "detections", "named", "TP", "FP", "FN", "precision", "recall", "F1",
                   "macro F1"],
                  [[idn["n_known_gt"], idn["n_detections"], idn["n_named"], idn["tp"], idn["fp"], idn["fn"],
                    idn["precision"], idn["recall"], idn["f1"], idn["macro_f1"]]]), "",
           _table(["FP unmatched", "FP on known", "FP on unknown", "FN not segmented", "FN reported unknown",
                   "FN wrong name"],
                  [[idn["fp_breakdown"]["unmatched"], idn["fp_breakdown"]["on_known_object"],
                    idn["fp_breakdown"]["on_unknown_object"], idn["fn_breakdown"]["not_segmented"],
                    idn["fn_breakdown"]["reported_unknown"], idn["fn_breakdown"]["wrong_name"]]]), ""]
    ags, unk = report["accuracy_given_segmentation"], report["unknown"]
    out += ["## Naming given segmentation and unknown objects", "",
            _table(["matched known", "correct", "accuracy", "unknown GT", "matched unknown", "rejected",
                    "true rejection", "known reported unknown", "false rejection"],
                   [[ags["matched_known_gt"], ags["correct"], ags["accuracy"], unk["n_unknown_gt"],
                     unk["matched_unknown_gt"], unk["rejected"], unk["true_rejection_rate"],
                     unk["known_reported_unknown"], unk["false_rejection_rate"]]]), ""]
    if "segmentation" in report:
        sg = report["segmentation"]
        out += ["## Segmentation (mask IoU >= 0.5, one to one)", "",
                _table(["GT", "segments", "matched", "precision", "recall", "F1", "mean IoU"],
                       [[sg["n_gt"], sg["n_pred"], sg["tp"], sg["precision"], sg["recall"], sg["f1"],
                         sg["mean_iou"]]]), ""]
        vis = report["by_visibility"]
        out += ["## By visibility", "",
                _table(["visibility", "GT", "segmented", "seg. recall", "TP", "FN", "recall",
                        "precision (matched)", "accuracy given seg."],
                       [[k, v["n_gt"], v["segmented"], v["segmentation_recall"], v["tp"], v["fn"],
                         v["recall"], v["precision_matched"], v["accuracy_given_segmentation"]]
                        for k, v in vis.items()]), ""]
    out += ["## By object distance from the sensor (grasping paper, Tables 1-2)", "",
            _table(["distance (m)", "GT", "known GT", "segmented", "TP", "recall", "named", "precision",
                    "F1"],
                   [[b["bin"], b["n_gt"], b["n_known_gt"], b["segmented"], b["tp"], b["recall"],
                     b["n_named"], b["precision"], b["f1"]] for b in report["distance_bins"]]), ""]
    out += ["## Per class", "",
            _table(["class", "GT", "TP", "FP", "FN", "precision", "recall", "F1"],
                   [[c, v["n_gt"], v["tp"], v["fp"], v["fn"], v["precision"], v["recall"], v["f1"]]
                    for c, v in report["per_class"].items()]), ""]
    conf = report["confusion"]
    short = [c if len(c) <= 12 else c[:11] + "…" for c in conf["cols"]]
    out += ["## Confusion matrix (rows: truth, columns: predicted)", "",
            _table(["truth \\ predicted", *short],
                   [[r, *row] for r, row in zip(conf["rows"], conf["matrix"])]),
            ""]
    dd = report["descriptor_distance"]
    bt = dd["best_f1_threshold"]
    out += ["## Descriptor distance of correct and wrong matches (RoboCup thesis, Table 1)", "",
            _table(["", "n", "mean", "std"],
                   [["correct", dd["n_correct"], dd["mean_correct"], dd["std_correct"]],
                    ["wrong", dd["n_wrong"], dd["mean_wrong"], dd["std_wrong"]]]), "",
            f"Threshold maximising F1 (accept distance <= t): t = {format_figure(bt['threshold'], 2)}, F1 "
            f"{format_figure(bt['f1'])} (precision {format_figure(bt['precision'])}, "
            f"recall {format_figure(bt['recall'])}).", ""]
    cal = report.get("calibration")
    if cal and cal["n"]:
        out += ["## Calibration of the confidence (reliability diagram; Guo et al. 2017)", "",
                _table(["confidence bin", "detections", "mean confidence", "share right"],
                       [[f"{lo:.1f}-{hi:.1f}", n, c, a] for lo, hi, n, c, a in
                        zip(cal["edges"][:-1], cal["edges"][1:], cal["count"], cal["confidence"], cal["accuracy"])
                        if n]), "",
                f"Expected calibration error {format_figure(cal['ece'])}, maximum {format_figure(cal['mce'])}.", ""]
    out += ["## Timing per frame (ms)", "",
            _table(["stage", "n", "mean", "std", "min", "median", "p90", "max", "fps"],
                   [[k, v["n"], v["mean"], v["std"], v["min"], v["median"], v["p90"], v["max"], v["fps"]]
                    for k, v in report["timing_ms"].items()]), "",
            f"Wall time {format_figure(s['wall_s'], 1)} s.", ""]
    if report.get("poses"):
        ps = report["poses"]
        out += ["## Poses", "",
                _table(["n", "rotation error mean (deg)", "median", "translation error mean (m)", "median"],
                       [[ps["n"], ps["rotation_error_deg"]["mean"], ps["rotation_error_deg"]["median"],
                         ps["translation_error_m"]["mean"], ps["translation_error_m"]["median"]]]), ""]
    if report.get("pose_recall"):
        pr = report["pose_recall"]
        out += [f"## Pose recall ({pr['criterion']})", "",
                _table(["named right with GT pose", "pose estimated", "pose recall", "of known GT",
                        "median ADD-S / d", "median ADD / d", "ADD recall"],
                       [[pr["n"], pr["n_estimated"], pr["recall"], pr["recall_of_known_gt"],
                         pr["adds_rel_median"], pr["add_rel_median"], pr["add_recall"]]]), "",
                _table(["BOP AR_MSSD", "median MSSD / d", "BOP AR_MSPD", "median MSPD (px)"],
                       [[pr.get("ar_mssd"), pr.get("mssd_rel_median"), pr.get("ar_mspd"),
                         pr.get("mspd_px_median")]]), "",
                _table(["class", "diameter (m)", "n", "pose right", "recall"],
                       [[c, v["diameter_m"], v["n"], v["correct"], v["recall"]]
                        for c, v in pr["per_class"].items()]), ""]
    if plots:
        out += ["## Plots", "", *[f"![{Path(p).stem}]({Path(p).name})" for p in plots], ""]
    if report["notes"]:
        out += ["## Notes", "", *[f"- {n}" for n in report["notes"]], ""]
    return "\n".join(out)


def write_bop_csv(report: dict[str, Any], path: Path) -> int:
    """Named detections with a pose in the BOP results format
    (``scene_id,im_id,obj_id,score,R,t,time``: R row-major 9 values, t in mm, time in s; scene_id =
    scene rank in the report, im_id 0, obj_id = 1 + rank of the name among the models). Returns rows."""
    names = {n: i + 1 for i, n in enumerate(report["models"])}
    scenes: dict[str, int] = {}
    ms_total = report["timing_ms"].get("total", {}).get("mean")
    rows = 0
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["scene_id", "im_id", "obj_id", "score", "R", "t", "time"])
        for d in report["detections"]:
            if d["pose"] is None or d["predicted"] == M.UNKNOWN or d["predicted"] not in names:
                continue
            sid = scenes.setdefault(d["scene"], len(scenes))
            pose = np.asarray(d["pose"], float)
            w.writerow([sid, 0, names[d["predicted"]], f"{d['confidence']:.6f}",
                        " ".join(f"{v:.8f}" for v in pose[:3, :3].ravel()),
                        " ".join(f"{v * 1000:.4f}" for v in pose[:3, 3]),
                        f"{ms_total / 1000:.4f}" if ms_total is not None else "-1"])
            rows += 1
    return rows


def write_report(run: EvaluationRun, out_dir: str | Path, *, plots: bool = True) -> dict[str, Any]:
    """Write report.json, report.md, the plots and (when poses exist) poses_bop.csv to ``out_dir``.
    Returns the report dict (with ``files``: what was written)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report = summarize(run)
    files: list[str] = []
    plot_files: list[str] = []
    if plots:
        from kinrec.evaluate.plots import write_plots

        plot_files = [str(p) for p in write_plots(report, out)]
        files += plot_files
    if any(d["pose"] is not None for d in report["detections"]):
        if write_bop_csv(report, out / "poses_bop.csv"):
            files.append(str(out / "poses_bop.csv"))
    (out / "report.md").write_text(report_markdown(report, plot_files))
    files = [str(out / "report.json"), str(out / "report.md"), *files]
    report["files"] = files
    (out / "report.json").write_text(json.dumps(report, indent=1, allow_nan=False))
    return report
