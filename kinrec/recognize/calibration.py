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

Above ``CALIBRATION_QUERY_VIEWS`` views the queries are a seeded per-object stratified sample
(``calibration_queries``), each still compared with every view: time linear in the database.
"""

from __future__ import annotations

import numpy as np

from kinrec.db.views import ModelViews
from kinrec.features import chi_square_many
from kinrec.recognize.thresholds import calibration_queries, f1_threshold, separating_threshold


def loo_distances(matrix: np.ndarray, names: np.ndarray, queries: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(Q,) nearest same-object distance (inf if the object has one view) and (Q,) nearest
    other-object distance of each query row of ``matrix`` (V, D) to every other row.

    queries: (Q,) int rows to use as queries (default every row, Q = V)."""
    queries = np.arange(len(matrix)) if queries is None else np.asarray(queries, np.int64)
    same = np.full(len(queries), np.inf)
    other = np.full(len(queries), np.inf)
    for j, i in enumerate(queries):
        d = chi_square_many(matrix[i], matrix)
        d[i] = np.inf
        is_same = names == names[i]
        if is_same.any():
            same[j] = d[is_same].min()
        if (~is_same).any():
            other[j] = d[~is_same].min()
    return same, other


def _distance_figures(matrix: np.ndarray, names: np.ndarray, prefix: str, queries: np.ndarray
                      ) -> tuple[dict, np.ndarray, np.ndarray]:
    """``<prefix>_unknown`` (balanced), ``_known_median``, ``_other_median`` of one descriptor, and
    the (Q,) same-object / other-object leave-one-view-out distances of the ``queries`` rows they
    come from."""
    stats: dict = {}
    same, other = loo_distances(matrix, names, queries)
    s = same[np.isfinite(same)]
    o = other[np.isfinite(other)]
    # With a single object, "other" is empty: only the known side can be described.
    stats[f"{prefix}_unknown"] = separating_threshold(same, other) if len(o) else (
        float(np.percentile(s, 95)) * 1.5 if len(s) else float("inf"))
    if len(s):
        stats[f"{prefix}_known_median"] = float(np.median(s))
    if len(o):
        stats[f"{prefix}_other_median"] = float(np.median(o))
    return stats, same, other


def calibrate_vfh(models: ModelViews) -> dict:
    """The ``vfh`` method's figures (``Method.calibrate``): unknown threshold, accept/reject bands
    (``vfh_accept``, ``vfh_reject``) and, per object (``per_object``), its view count and the median
    VFH distance of its views to their nearest other view of the same object and of another object
    (the thesis' Table 1 evidence for where an unknown threshold lies). Above
    ``CALIBRATION_QUERY_VIEWS`` views the medians are of the sampled query views."""
    names = models.names
    if len(names) < 2 or "vfh" not in models.descriptors:
        return {}
    queries = calibration_queries(names)
    stats, same, other = _distance_figures(models.descriptors["vfh"], names, "vfh", queries)
    s, o = same[np.isfinite(same)], other[np.isfinite(other)]
    per: dict[str, dict[str, float | None]] = {}
    query_names = names[queries]
    for n in np.unique(names):
        sel = query_names == n
        fin_s, fin_o = same[sel][np.isfinite(same[sel])], other[sel][np.isfinite(other[sel])]
        per[str(n)] = {"views": int((names == n).sum()),
                       "same_median": float(np.median(fin_s)) if len(fin_s) else None,
                       "other_median": float(np.median(fin_o)) if len(fin_o) else None}
    stats["per_object"] = per
    stats["vfh_accept"] = float(min(40.0, np.percentile(s, 25))) if len(s) else 40.0
    stats["vfh_reject"] = float(max(200.0, np.percentile(o, 99) * 1.5)) if len(o) else 200.0
    return stats


def calibrate_fpfh_hue(models: ModelViews) -> dict:
    """The ``fpfh-hue`` method's figures (``Method.calibrate``): ``fpfh_hue_unknown`` is the F1
    threshold of nearest-view naming (``f1_threshold``), the balanced one is kept as
    ``fpfh_hue_unknown_balanced``."""
    names = models.names
    if len(names) < 2 or "fpfh_hue" not in models.descriptors:
        return {}
    stats, same, other = _distance_figures(models.descriptors["fpfh_hue"], names, "fpfh_hue",
                                           calibration_queries(names))
    if np.isfinite(other).any():
        stats["fpfh_hue_unknown_balanced"] = stats["fpfh_hue_unknown"]
        stats["fpfh_hue_unknown"] = f1_threshold(np.minimum(same, other), same < other)
    return stats


def calibrate(models: ModelViews) -> dict:
    """Calibration figures stored in the database's stats: every registered method's
    ``Method.calibrate`` (``kinrec.recognize.registry.calibrate_all``)."""
    from kinrec.recognize.registry import calibrate_all

    return calibrate_all(models)


def calibrate_arrays(descriptors: dict[str, np.ndarray], names: np.ndarray) -> dict:
    """``calibrate`` from descriptor matrices (V, D) and (V,) object names alone."""
    return calibrate(names_and_descriptors(descriptors, names))


def names_and_descriptors(descriptors: dict[str, np.ndarray], names: np.ndarray) -> ModelViews:
    """A ``ModelViews`` holding only names and (V, D) descriptors: what ``Method.calibrate`` reads
    (training calibrates old + new views this way without loading every cloud)."""
    v = len(names)
    empty = np.zeros((v, 3))
    return ModelViews(names=np.asarray(names), categories=np.asarray(names), colors=np.full(v, ""),
                      sources=np.full(v, ""), descriptors=dict(descriptors), centroids=empty, sizes=empty,
                      n_points=np.zeros(v, np.int64), cloud_points=np.zeros((0, 3), np.float32),
                      cloud_offsets=np.zeros(v + 1, np.int64), cloud_normals=None,
                      poses=np.full((v, 4, 4), np.nan))
