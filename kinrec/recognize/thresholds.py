"""Threshold searches over descriptor distances: the F1-maximising and the balanced-accuracy
threshold. Used by training-time calibration (``kinrec.recognize.calibration``) and re-exported by
``kinrec.evaluate.metrics`` for the reports; they sit at recognize's rank so calibration never
imports ``evaluate``."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

__all__ = ["CALIBRATION_QUERY_VIEWS", "CALIBRATION_SEED", "best_f1_threshold", "calibration_queries",
           "f1_threshold", "precision_recall_f1", "ratio", "separating_threshold"]

CALIBRATION_QUERY_VIEWS = 2000
"""Query views of every training-time calibration at most. Each leave-one-view-out calibration
compares every query with every view, so with all V views as queries it costs V^2 comparisons (62-89 s
at 1,072 real views, hours at the Washington dataset's 2.5 10^5). Above this many views a seeded,
per-object stratified sample of this many queries is taken (each still compared with *every* view),
so calibration grows linearly with the database; at or below it every view is a query, as before.
2,000 queries put a threshold's sampling error well under its spread between objects
(``bench/bench_scale.py``, part ``calibrate``)."""

CALIBRATION_SEED = 0
"""Seed of the query sample: one database always gets the same thresholds."""


def calibration_queries(names: np.ndarray, limit: int | None = None, seed: int | None = None
                        ) -> np.ndarray:
    """The views a calibration uses as leave-one-view-out queries: (Q,) int64 ascending rows.

    Every row (``arange(V)``) when V <= ``limit`` (default ``CALIBRATION_QUERY_VIEWS``, read at call
    time); else a per-object stratified sample without replacement: each object keeps
    ``max(1, round(limit * n_object / V))`` of its views (so every object is represented in proportion
    to its views, and the total is ``limit`` give or take one per object), drawn with
    ``numpy.random.default_rng(seed)`` (default ``CALIBRATION_SEED``, read at call time) over the
    objects in sorted-name order: deterministic.

    names: (V,) object name of each view.
    """
    names = np.asarray(names)
    v = len(names)
    limit = CALIBRATION_QUERY_VIEWS if limit is None else int(limit)
    if v <= limit:
        return np.arange(v, dtype=np.int64)
    rng = np.random.default_rng(CALIBRATION_SEED if seed is None else seed)
    unique, inverse = np.unique(names, return_inverse=True)
    order = np.argsort(inverse, kind="stable")
    starts = np.r_[0, np.cumsum(np.bincount(inverse, minlength=len(unique)))]
    picked = []
    for j in range(len(unique)):
        rows = order[starts[j]:starts[j + 1]]
        quota = min(len(rows), max(1, int(round(limit * len(rows) / v))))
        picked.append(rng.choice(rows, quota, replace=False))
    return np.sort(np.concatenate(picked)).astype(np.int64)


def nearest_other(distance_row: Callable[[int], np.ndarray], queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each query view's nearest *other* view: (Q,) int64 rows and (Q,) their distances.

    distance_row: i -> (V,) distances of view i to every view (lower is better), one row at a time
    so that memory stays O(V) at any database size; queries: (Q,) int rows (``calibration_queries``).
    """
    queries = np.asarray(queries, np.int64)
    best = np.empty(len(queries), np.int64)
    nearest = np.empty(len(queries))
    for j, i in enumerate(queries.tolist()):
        dist = np.array(distance_row(i), dtype=np.float64)
        dist[i] = np.inf
        best[j] = int(dist.argmin())
        nearest[j] = dist[best[j]]
    return best, nearest


def ratio(num: float, den: float) -> float:
    """num / den, NaN when den is 0."""
    return float(num) / float(den) if den else float("nan")


def precision_recall_f1(tp: int, fp: int, fn: int) -> tuple[float, float, float]:
    """Precision TP / (TP + FP), recall TP / (TP + FN) and F1 = 2PR / (P + R) = 2TP / (2TP + FP + FN).

    Each is NaN when its denominator is 0 (van Rijsbergen, *Information Retrieval*, 1979, ch. 7).
    """
    return ratio(tp, tp + fp), ratio(tp, tp + fn), ratio(2 * tp, 2 * tp + fp + fn)


def best_f1_threshold(distances: Sequence[float], candidate_correct: Sequence[bool], n_relevant: float,
                      weights: Sequence[float] | None = None) -> dict[str, float | int]:
    """The descriptor-distance threshold t (accept distance <= t) that maximises identity F1.

    For each candidate t (every finite distance, and +inf = accept all): TP = accepted detections
    whose best candidate is correct, FP = accepted others, FN = ``n_relevant`` - TP. Ties in F1 keep
    the smallest t. (The reference's open-set threshold is chosen this way.) With ``weights`` (one per
    detection), TP, FP and ``n_relevant`` are sums of weights instead of counts.
    """
    d = np.asarray(distances, dtype=np.float64)
    c = np.asarray(candidate_correct, dtype=bool)
    best = {"threshold": float("nan"), "f1": float("nan"), "precision": float("nan"),
            "recall": float("nan"), "tp": 0, "fp": 0, "fn": n_relevant}
    cands = np.r_[np.unique(d[np.isfinite(d)]), np.inf]
    # accepted correct / wrong detections at every candidate at once (sorted counts, not a pass each)
    if weights is None:
        tps = np.searchsorted(np.sort(d[c]), cands, side="right").tolist()
        fps = np.searchsorted(np.sort(d[~c]), cands, side="right").tolist()
    else:
        w = np.asarray(weights, dtype=np.float64)
        tps, fps = (_weight_at_or_below(d[m], w[m], cands) for m in (c, ~c))
    for t, tp, fp in zip(cands, tps, fps):
        p, r, f1 = precision_recall_f1(tp, fp, n_relevant - tp)
        if np.isfinite(f1) and (not np.isfinite(best["f1"]) or f1 > best["f1"] + 1e-12):
            best = {"threshold": float(t), "f1": f1, "precision": p, "recall": r, "tp": tp, "fp": fp,
                    "fn": n_relevant - tp}
    return best


def _weight_at_or_below(d: np.ndarray, w: np.ndarray, cands: np.ndarray) -> list[float]:
    """Summed weights ``w`` of the distances ``d`` at or below each of ``cands`` (ascending)."""
    order = np.argsort(d, kind="stable")
    total = np.r_[0.0, np.cumsum(w[order])]
    return total[np.searchsorted(d[order], cands, side="right")].tolist()


def separating_threshold(known: np.ndarray, unknown: np.ndarray) -> float:
    """The distance t maximising balanced accuracy of "known iff d <= t"."""
    known = known[np.isfinite(known)]
    unknown = unknown[np.isfinite(unknown)]
    if len(known) == 0 or len(unknown) == 0:
        return float("inf")
    cands = np.unique(np.concatenate([known, unknown]))
    tpr = np.searchsorted(np.sort(known), cands, side="right") / len(known)
    tnr = 1 - np.searchsorted(np.sort(unknown), cands, side="right") / len(unknown)
    j = int(np.argmax(tpr + tnr))
    nxt = cands[j + 1] if j + 1 < len(cands) else cands[j]
    return float((cands[j] + nxt) / 2)


def f1_threshold(distance: np.ndarray, correct: np.ndarray) -> float:
    """The unknown threshold from nearest-view matches: the distance that maximises their identity F1
    (``best_f1_threshold``, every view relevant), moved halfway to the next
    larger distance so that a view at exactly that distance is not on the edge.

    distance: (V,) nearest-view distances; correct: (V,) bool, that view is of the same object.
    inf when nothing is ever named correctly (rejection then buys nothing).
    """
    d = np.asarray(distance, dtype=np.float64)
    best = best_f1_threshold(d, np.asarray(correct, dtype=bool), len(d))
    t = best["threshold"]
    if best["tp"] == 0 or not np.isfinite(t):
        return float("inf")
    above = d[d > t]
    return float((t + above.min()) / 2) if len(above) else float(t * 1.5)
