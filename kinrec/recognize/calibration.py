"""Thresholds calibrated from the database itself (no test data): leave-one-view-out distances.

For each training view, its nearest other view of the same object gives a *known* distance and its
nearest view of any other object an *unknown-like* distance (what an object absent from the
database would see).

- ``vfh``: the threshold that best separates the two (maximum balanced accuracy) is the unknown
  threshold; accept/reject bands follow the grasping paper's 40/200 spirit: accept below the known
  distances' quartile, reject far above the unknown-like distances.
- ``fpfh_hue``: as the RoboCup thesis chooses its threshold from the distances of correct and wrong
  matches (its Table 1), the threshold maximises the F1 of naming each training view by its nearest
  other view, accepted when nearer than the threshold (``f1_threshold``). Objects with a single view
  count there as the unknown objects they would be, so the rejection weighs unknowns as often as the
  database has them. The balanced threshold is kept as ``fpfh_hue_unknown_balanced``.
"""

from __future__ import annotations

import numpy as np

from kinrec.db.views import ModelViews
from kinrec.features import chi_square_many


def loo_distances(matrix: np.ndarray, names: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(V,) nearest same-object distance (inf if the object has one view) and (V,) nearest
    other-object distance, for each row of ``matrix`` (V, D)."""
    v = len(matrix)
    same = np.full(v, np.inf)
    other = np.full(v, np.inf)
    for i in range(v):
        d = chi_square_many(matrix[i], matrix)
        d[i] = np.inf
        is_same = names == names[i]
        if is_same.any():
            same[i] = d[is_same].min()
        if (~is_same).any():
            other[i] = d[~is_same].min()
    return same, other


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
    (``kinrec.evaluate.metrics.best_f1_threshold``, every view relevant), moved halfway to the next
    larger distance so that a view at exactly that distance is not on the edge.

    distance: (V,) nearest-view distances; correct: (V,) bool, that view is of the same object.
    inf when nothing is ever named correctly (rejection then buys nothing).
    """
    from kinrec.evaluate.metrics import best_f1_threshold

    d = np.asarray(distance, dtype=np.float64)
    best = best_f1_threshold(d, np.asarray(correct, dtype=bool), len(d))
    t = best["threshold"]
    if best["tp"] == 0 or not np.isfinite(t):
        return float("inf")
    above = d[d > t]
    return float((t + above.min()) / 2) if len(above) else float(t * 1.5)


def calibrate(models: ModelViews) -> dict:
    """Calibration figures stored in the database's stats."""
    return calibrate_arrays(models.descriptors, models.names)


def calibrate_arrays(descriptors: dict[str, np.ndarray], names: np.ndarray) -> dict:
    """``calibrate`` from descriptor matrices (V, D) and (V,) object names.

    Also per object (``per_object``): its view count and the median VFH distance of its views to
    their nearest other view of the same object and of another object (the thesis' Table 1 evidence
    for where an unknown threshold lies).
    """
    stats: dict = {}
    if len(names) < 2:
        return stats
    for key, prefix in (("vfh", "vfh"), ("fpfh_hue", "fpfh_hue")):
        if key not in descriptors:
            continue
        same, other = loo_distances(descriptors[key], names)
        s = same[np.isfinite(same)]
        o = other[np.isfinite(other)]
        # With a single object, "other" is empty: only the known side can be described.
        balanced = separating_threshold(same, other) if len(o) else (
            float(np.percentile(s, 95)) * 1.5 if len(s) else float("inf"))
        stats[f"{prefix}_unknown"] = balanced
        if prefix == "fpfh_hue" and len(o):
            stats["fpfh_hue_unknown_balanced"] = balanced
            stats["fpfh_hue_unknown"] = f1_threshold(np.minimum(same, other), same < other)
        if len(s):
            stats[f"{prefix}_known_median"] = float(np.median(s))
        if len(o):
            stats[f"{prefix}_other_median"] = float(np.median(o))
        if prefix == "vfh":
            per: dict[str, dict[str, float]] = {}
            for n in np.unique(names):
                sel = names == n
                fin_s, fin_o = same[sel][np.isfinite(same[sel])], other[sel][np.isfinite(other[sel])]
                per[str(n)] = {"views": int(sel.sum()),
                               "same_median": float(np.median(fin_s)) if len(fin_s) else None,
                               "other_median": float(np.median(fin_o)) if len(fin_o) else None}
            stats["per_object"] = per
            stats["vfh_accept"] = float(min(40.0, np.percentile(s, 25))) if len(s) else 40.0
            stats["vfh_reject"] = float(max(200.0, np.percentile(o, 99) * 1.5)) if len(o) else 200.0
    return stats
