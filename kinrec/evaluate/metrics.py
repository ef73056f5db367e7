"""Evaluation metrics: pure functions over per-detection arrays, one per metric (BOP ``pose_error.py``
style). Undefined ratios (0 / 0) are NaN; reports write them as null.

Conventions of the arguments (one entry per detection unless said otherwise):
    truth: the matched ground-truth name, or None for a detection matching no object.
    predicted: the reported name, ``"unknown"`` when the recogniser rejected the object.
    truth_known: whether the matched object is one the models were trained on (False for objects
        held out as unknown, and for unmatched detections).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from kinrec.recognize.thresholds import best_f1_threshold, precision_recall_f1
from kinrec.recognize.thresholds import ratio as _ratio

__all__ = ["DISTANCE_BINS", "MISSED", "NO_OBJECT", "UNKNOWN", "accuracy", "auc", "average_precision",
           "best_f1_threshold", "confusion_matrix", "distance_bin", "distance_statistics",
           "identity_scores", "macro_average", "per_class_scores", "precision_recall_curve",
           "precision_recall_f1", "rates_at_operating_point", "roc_auc", "roc_curve", "rotation_error",
           "timing_statistics", "translation_error"]

UNKNOWN = "unknown"
MISSED = "missed"
NO_OBJECT = "(no object)"
# Object distance bins (m) of the grasping paper's Tables 1-2; a distance goes to the bin that holds it
# rounded to the centimetre, as the paper's bins are written.
DISTANCE_BINS: tuple[tuple[float, float], ...] = ((0.50, 0.80), (0.81, 1.10), (1.11, 1.50))


def identity_scores(truth: Sequence[str | None], predicted: Sequence[str], truth_known: Sequence[bool],
                    n_known_gt: int) -> dict[str, float | int | dict[str, int]]:
    """Identity precision, recall, F1 of named detections (the reference protocol's scoring).

    ``../shared/reference/anchor_scenes_learn_loso.json`` ``protocol``: TP = a detection matched
    (one to one) to a known object and correctly named; FP = a named (not ``unknown``) detection that
    is unmatched or wrong; FN = a known ground-truth object not correctly named, so
    FN = ``n_known_gt`` - TP. Breakdowns: FP by what the detection lay on (nothing, a known object,
    an unknown object); FN by why (no detection matched it, reported ``unknown``, wrong name).

    n_known_gt: ground-truth objects the models know (every scene, every fold).
    """
    t = list(truth)
    p = list(predicted)
    k = [bool(x) for x in truth_known]
    named = [x != UNKNOWN for x in p]
    correct = [named[i] and k[i] and t[i] == p[i] for i in range(len(p))]
    tp = sum(correct)
    fp = sum(named) - tp
    fn = n_known_gt - tp
    matched_known = sum(1 for i in range(len(p)) if t[i] is not None and k[i])
    precision, recall, f1 = precision_recall_f1(tp, fp, fn)
    return {
        "n_known_gt": int(n_known_gt), "n_detections": len(p), "n_named": sum(named),
        "tp": tp, "fp": fp, "fn": fn, "precision": precision, "recall": recall, "f1": f1,
        "fp_breakdown": {
            "unmatched": sum(1 for i in range(len(p)) if named[i] and t[i] is None),
            "on_known_object": sum(1 for i in range(len(p)) if named[i] and t[i] is not None and k[i]
                                   and not correct[i]),
            "on_unknown_object": sum(1 for i in range(len(p)) if named[i] and t[i] is not None
                                     and not k[i]),
        },
        "fn_breakdown": {
            "not_segmented": int(n_known_gt) - matched_known,
            "reported_unknown": sum(1 for i in range(len(p)) if t[i] is not None and k[i] and not named[i]),
            "wrong_name": sum(1 for i in range(len(p)) if t[i] is not None and k[i] and named[i]
                              and not correct[i]),
        },
    }


def per_class_scores(truth: Sequence[str | None], predicted: Sequence[str], truth_known: Sequence[bool],
                     known_gt_names: Sequence[str]) -> dict[str, dict[str, float | int]]:
    """Precision, recall, F1 of each class, one-vs-rest, with ``identity_scores``' TP/FP/FN.

    For class c: TP_c = detections correctly named c; FP_c = named-c detections that are not TP;
    FN_c = known ground-truth objects of class c (``known_gt_names``, one entry per object) not
    correctly named. Classes: every known ground-truth name and every name predicted (sorted).
    """
    t, p, k = list(truth), list(predicted), [bool(x) for x in truth_known]
    classes = sorted(set(known_gt_names) | {x for x in p if x != UNKNOWN})
    n_gt = {c: 0 for c in classes}
    for name in known_gt_names:
        n_gt[name] += 1
    out = {}
    for c in classes:
        tp = sum(1 for i in range(len(p)) if p[i] == c and k[i] and t[i] == c)
        fp = sum(1 for i in range(len(p)) if p[i] == c) - tp
        fn = n_gt[c] - tp
        precision, recall, f1 = precision_recall_f1(tp, fp, fn)
        out[c] = {"n_gt": n_gt[c], "tp": tp, "fp": fp, "fn": fn,
                  "precision": precision, "recall": recall, "f1": f1}
    return out


def macro_average(per_class: dict[str, dict[str, float | int]], key: str) -> float:
    """Unweighted mean of ``key`` over classes, an undefined (NaN) class value counting as 0
    (scikit-learn's ``zero_division=0`` convention); NaN when there is no class."""
    values = [0.0 if not np.isfinite(v[key]) else float(v[key]) for v in per_class.values()]
    return float(np.mean(values)) if values else float("nan")


def accuracy(truth: Sequence[str | None], predicted: Sequence[str], truth_known: Sequence[bool]) -> float:
    """Fraction of test items named right: a known object by its name, an unknown one as ``unknown``.

    For view datasets (one test view = one item); with no unknown objects this is top-1 accuracy.
    """
    t, p, k = list(truth), list(predicted), list(truth_known)
    if not p:
        return float("nan")
    right = sum(1 for i in range(len(p)) if (p[i] == t[i] if k[i] else p[i] == UNKNOWN))
    return right / len(p)


def confusion_matrix(truth: Sequence[str], predicted: Sequence[str], rows: Sequence[str],
                     cols: Sequence[str]) -> np.ndarray:
    """(len(rows), len(cols)) int64 counts of (truth, predicted) pairs; pairs whose label is in
    neither list are ignored. Callers use ``NO_OBJECT`` as the truth of unmatched detections and
    ``MISSED`` as the prediction for ground-truth objects no detection matched."""
    r = {name: i for i, name in enumerate(rows)}
    c = {name: j for j, name in enumerate(cols)}
    m = np.zeros((len(rows), len(cols)), dtype=np.int64)
    for a, b in zip(truth, predicted):
        if a in r and b in c:
            m[r[a], c[b]] += 1
    return m


def distance_bin(distances: Sequence[float | None], bins: Sequence[tuple[float, float]] = DISTANCE_BINS
                 ) -> np.ndarray:
    """(N,) int64 index of the bin holding each distance rounded to 1 cm (lo <= d <= hi), -1 outside
    every bin or None. Default bins: 0.50-0.80, 0.81-1.10, 1.11-1.50 m (grasping paper, Tables 1-2)."""
    out = np.full(len(distances), -1, dtype=np.int64)
    for i, d in enumerate(distances):
        if d is None or not np.isfinite(d):
            continue
        cm = round(float(d) * 100)
        for b, (lo, hi) in enumerate(bins):
            if round(lo * 100) <= cm <= round(hi * 100):
                out[i] = b
                break
    return out


def roc_curve(scores: Sequence[float], positive: Sequence[bool]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ROC curve of a score (higher = more likely positive).

    Returns (fpr, tpr, thresholds), each (T + 1,) float64: point k accepts every item with
    score >= thresholds[k]; the first point is (0, 0) at threshold +inf. Tied scores move together
    (one point per distinct score). Fawcett, "An introduction to ROC analysis", Pattern Recognition
    Letters 27 (2006), Algorithm 1. tpr (fpr) is NaN when there is no positive (negative).
    """
    s = np.asarray(scores, dtype=np.float64)
    y = np.asarray(positive, dtype=bool)
    order = np.argsort(-s, kind="mergesort")
    s, y = s[order], y[order]
    last = np.r_[np.flatnonzero(np.diff(s) != 0), len(s) - 1] if len(s) else np.zeros(0, np.int64)
    tps = np.cumsum(y)[last] if len(s) else np.zeros(0)
    fps = (last + 1) - tps
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    tpr = np.r_[0.0, tps] / n_pos if n_pos else np.full(len(last) + 1, np.nan)
    fpr = np.r_[0.0, fps] / n_neg if n_neg else np.full(len(last) + 1, np.nan)
    return fpr.astype(np.float64), tpr.astype(np.float64), np.r_[np.inf, s[last]]


def auc(x: np.ndarray, y: np.ndarray) -> float:
    """Area under a curve by the trapezoidal rule (x increasing); NaN if any value is NaN.

    For a ROC curve this equals the Mann-Whitney probability that a random positive scores above a
    random negative, ties counting 1/2 (Hanley & McNeil, Radiology 143, 1982).
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 2 or not (np.isfinite(x).all() and np.isfinite(y).all()):
        return float("nan")
    return float(np.sum(np.diff(x) * (y[1:] + y[:-1]) / 2))


def roc_auc(scores: Sequence[float], positive: Sequence[bool]) -> float:
    """ROC AUC of a score (higher = positive): ``auc(*roc_curve(scores, positive)[:2])``."""
    fpr, tpr, _ = roc_curve(scores, positive)
    return auc(fpr, tpr)


def rates_at_operating_point(accepted: Sequence[bool], positive: Sequence[bool]) -> tuple[float, float]:
    """(TPR, TNR) of a decision: TPR = accepted positives / positives, TNR = rejected negatives /
    negatives (NaN when there is none)."""
    a = np.asarray(accepted, bool)
    y = np.asarray(positive, bool)
    return _ratio(np.sum(a & y), np.sum(y)), _ratio(np.sum(~a & ~y), np.sum(~y))


def precision_recall_curve(scores: Sequence[float], positive: Sequence[bool], n_relevant: int | None = None
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Precision-recall curve of a ranked list (higher score first, ties together).

    n_relevant: the recall denominator (e.g. every known ground-truth object, found or not); default
    the number of positives. Returns (precision, recall, thresholds), (T,) float64, point k accepting
    scores >= thresholds[k]. (Manning, Raghavan & Schütze, *Introduction to IR*, 2008, section 8.4.)
    """
    s = np.asarray(scores, dtype=np.float64)
    y = np.asarray(positive, dtype=bool)
    n_rel = int(y.sum()) if n_relevant is None else int(n_relevant)
    if not len(s):
        return np.zeros(0), np.zeros(0), np.zeros(0)
    order = np.argsort(-s, kind="mergesort")
    s, y = s[order], y[order]
    last = np.r_[np.flatnonzero(np.diff(s) != 0), len(s) - 1]
    tps = np.cumsum(y)[last].astype(np.float64)
    precision = tps / (last + 1)
    recall = tps / n_rel if n_rel else np.full(len(last), np.nan)
    return precision, recall, s[last]


def average_precision(precision: np.ndarray, recall: np.ndarray) -> float:
    """AP = Σ_k (R_k - R_{k-1}) P_k with R_0 = 0: the step-wise area under the precision-recall curve
    without interpolation (scikit-learn ``average_precision_score``). NaN when recall is undefined."""
    p, r = np.asarray(precision, float), np.asarray(recall, float)
    if not len(r) or not np.isfinite(r).all():
        return float("nan")
    return float(np.sum(np.diff(np.r_[0.0, r]) * p))


def distance_statistics(distances: Sequence[float], correct: Sequence[bool]) -> dict[str, float | int]:
    """Mean and standard deviation (population) of the descriptor distance of correct and of wrong
    matches (RoboCup thesis, Table 1). Non-finite distances are left out."""
    d = np.asarray(distances, dtype=np.float64)
    c = np.asarray(correct, dtype=bool)
    ok = np.isfinite(d)
    out: dict[str, float | int] = {}
    for key, sel in (("correct", c & ok), ("wrong", ~c & ok)):
        out[f"n_{key}"] = int(sel.sum())
        out[f"mean_{key}"] = float(d[sel].mean()) if sel.any() else float("nan")
        out[f"std_{key}"] = float(d[sel].std()) if sel.any() else float("nan")
    return out


def timing_statistics(ms: Sequence[float]) -> dict[str, float | int]:
    """Mean ± std (population), min, median, p90, max of per-frame times (ms), and fps = 1000 / mean."""
    v = np.asarray([x for x in ms if x is not None and np.isfinite(x)], dtype=np.float64)
    if not len(v):
        return {"n": 0, "mean": float("nan"), "std": float("nan"), "min": float("nan"),
                "median": float("nan"), "p90": float("nan"), "max": float("nan"), "fps": float("nan")}
    mean = float(v.mean())
    return {"n": int(len(v)), "mean": mean, "std": float(v.std()), "min": float(v.min()),
            "median": float(np.median(v)), "p90": float(np.percentile(v, 90)), "max": float(v.max()),
            "fps": 1000.0 / mean if mean > 0 else float("nan")}


def rotation_error(r_est: np.ndarray, r_gt: np.ndarray) -> float:
    """Angle (degrees) of the rotation between two (3, 3) rotation matrices:
    e_R = arccos((tr(R_est R_gtᵀ) - 1) / 2) (BOP toolkit ``pose_error.re``; Hodaň et al., ECCV 2018)."""
    cos = (np.trace(np.asarray(r_est, float) @ np.asarray(r_gt, float).T) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def translation_error(t_est: np.ndarray, t_gt: np.ndarray) -> float:
    """Euclidean distance ||t_est - t_gt|| between two (3,) translations, in their unit
    (BOP toolkit ``pose_error.te``)."""
    return float(np.linalg.norm(np.asarray(t_est, float).ravel() - np.asarray(t_gt, float).ravel()))
