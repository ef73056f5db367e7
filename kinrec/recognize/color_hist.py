"""The 2D colour-histogram pipeline (Neves et al.): each object's region of interest in the RGB image
-> its masked H-S histogram (OpenCV ``calcHist``; database key ``hs_hist``) -> compared with every
database view by one of OpenCV's ``compareHist`` measures (``--compare``) -> the best view names the
object unless its score is past a threshold calibrated at training.

``--compare`` defaults to Bhattacharyya, the best of the four on ``mosd/learn`` (leave one scene
out, ground-truth masks; ``bench/bench_hough2d.py``): 0.908 named, against intersection 0.899,
correlation 0.826 and OpenCV's chi-square 0.743.

Unknown objects (``--unknown``): by default the best distance d is weighed by the nearest-neighbour
distance ratio r = d / d2, d2 the distance of the best view of the second-best *other* object
(Lowe's ratio; Junior et al. 2017, "Nearest neighbors distance ratio open-set classifier"): the
score s = d r is past its threshold when the object is far from every view *or* about as near to
two objects. Its threshold is calibrated on the database itself, each view once a known query
(leave its scene out) and once an unknown one (leave its object and its scene out). On mosd/learn
s separates known from unknown queries better than d (AUC 0.890 against 0.881); on mosd/dev it
raised identity F1 from 0.531 (d, closed-set threshold) to 0.578 (``bench/bench_hough2d.py``).

Two more unknown rules, not the default (``bench/bench_hough2d.py``, the second round's table; every
threshold calibrated on mosd/learn): ``unknown = "cohort"``, the best object's distance over the
mean distance of every other object's best view (test normalisation with the database's other
objects as the cohort, Auckenthaler et al. 2000, in its ratio form): a better learn separation than
NNDR (AUC 0.904 against 0.890) and a better best-case dev F1 (0.694 against 0.636 at a threshold
fitted on dev), but its learn-calibrated threshold is stricter than dev's cluttered scenes need
(dev identity F1 0.507). And ``calibration = "per-object"``: each object its own threshold,
calibrated on the open-set queries that named it and shrunk to the global one
(``per_object_thresholds``): learn F1 0.798 against 0.696 for NNDR and 0.835 for the cohort score
(thresholds calibrated on the other scenes, leave one scene out), dev 0.480 and 0.543. dev's known
objects lie farther from their views than learn's left-out ones, so the stricter thresholds of
well-seen objects reject them.

Keypoints (``keypoints = "orb"`` or ``"sift"``, off by default): the views are ranked by
d - w ln(1 + n), n the view's RANSAC homography inliers (``kinrec.recognize.keypoints``): two
objects of one colour (white mugs and bowls) are told apart by their texture. On mosd/learn (leave
one scene out, ground-truth masks) ORB at w = 0.1 names 0.913 of the fully visible objects (0.917 of
all) against 0.884 (0.908) by the histogram alone, at ORB's cost per object. Every w from 0.05 to 1
names 0.913 of the fully visible ones; 0.05 names one more of all (0.927) and 0.02 falls back to
the histogram's 0.908, so 0.1, inside the plateau, is kept. (Stop 11's 0.928 came from a keypoint
index that was not yet seeded, whose matches depended on what had run before it.)
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np

from kinrec.db.views import ModelViews
from kinrec.errors import InputError
from kinrec.features import HIGHER_IS_BETTER, compare_hist_many, hs_histogram
from kinrec.recognize.config import DescribeConfig
from kinrec.recognize.description import ObjectDescription
from kinrec.recognize.detection import UNKNOWN, Detection
from kinrec.recognize.hough import scene_image_object
from kinrec.recognize.image_object import top_hypotheses
from kinrec.recognize.registry import Method, SceneContext, register
from kinrec.recognize.thresholds import best_f1_threshold, calibration_queries, f1_threshold, nearest_other

COMPARES = tuple(HIGHER_IS_BETTER)
KEYPOINT_KINDS = ("none", "orb", "sift")
UNKNOWN_SCORES = ("nndr", "distance", "cohort")
"""``--unknown``: "nndr" the distance times the nearest-neighbour distance ratio, with its open-set
threshold (the default); "distance" the best distance alone, with the closed-set threshold
(``color_hist_threshold``; kinrec before issue 9's second pass); "cohort" the best object's distance
over the mean of the other objects' (``cohort_score``), with its open-set threshold."""
CALIBRATIONS = ("global", "per-object")
"""``[color_hist] calibration``: one open-set threshold for every object, or each object its own
(``per_object_thresholds``)."""
PER_OBJECT_SHRINK = 5.0
"""m, the pseudo-count of queries at the global threshold that each object's own threshold is shrunk
with (``per_object_thresholds``): chosen on mosd/learn, thresholds calibrated on the other scenes'
open-set queries (leave one scene out), by the sum of the NNDR and cohort scores' F1: 0.798 + 0.835
at m = 5, 0.800 + 0.831 at 2, 0.769 + 0.839 at 10 (``bench/bench_hough2d.py``)."""


@dataclass(frozen=True)
class ColorHistConfig:
    """The ``color-hist`` pipeline (Neves et al.). TOML: ``[color_hist]``."""

    compare: str = "bhattacharyya"
    """OpenCV comparison: correlation, chisqr, intersection or bhattacharyya (the best on mosd/learn)."""
    threshold: float | None = None
    """Score past which an object is unknown: with ``unknown = "nndr"`` the largest NNDR score s
    accepted; with "distance" a distance above it for chisqr / bhattacharyya, a similarity below it
    for correlation / intersection. None: the database's calibrated ``color_hist_<compare>_nndr``
    (open-set F1 maximum; computed at load for a database trained before it) or
    ``color_hist_<compare>`` (leave-one-view-out F1 maximum)."""
    k: int = 5
    """Hypotheses (distinct objects) reported, best first."""
    unknown: str = "nndr"
    """Unknown score: "nndr" (distance x nearest-neighbour distance ratio, open-set threshold
    ``color_hist_<compare>_nndr``; the better known/unknown separation on mosd/learn than the
    distance, and the best dev identity F1 of the learn-calibrated rules), "cohort" (``cohort_score``,
    threshold ``color_hist_<compare>_cohort``; the best separation on learn and dev, but a threshold
    too strict for dev) or "distance" (the best score alone, closed-set threshold
    ``color_hist_<compare>``)."""
    calibration: str = "global"
    """Open-set threshold of "nndr" / "cohort": "global" (one for all objects) or "per-object" (each
    object's own, ``color_hist_<compare>_<unknown>_per_object``; better on learn, worse on dev)."""
    keypoints: str = "none"
    """Keypoints that re-rank the views (``keypoint_ranking``): "none", "orb" or "sift" (the
    database must hold them: ``kinrec train`` stores both). ORB with ``keypoint_weight`` 0.1 named
    0.913 of mosd/learn's fully visible objects against the histogram's 0.884; off by default for the
    2 ms budget of the histogram alone."""
    keypoint_weight: float = 0.1
    """w of d - w ln(1 + inliers): chosen on mosd/learn (0.05-1 name the same fully visible objects
    with ORB or SIFT, 0.05 one more of all with ORB; 0.1 sits inside that plateau;
    ``bench/bench_hough2d.py``)."""


def _as_distance(scores: np.ndarray, compare: str) -> np.ndarray:
    """Scores turned into 'lower is better' (similarities negated)."""
    return -scores if HIGHER_IS_BETTER[compare] else scores


def _positive_distance(scores: np.ndarray, compare: str) -> np.ndarray:
    """Scores as distances >= 0 (similarities s as 1 - s: correlation's in [0, 2], intersection's
    in [0, 1] for normalised histograms), so that ratios of distances mean something."""
    return 1.0 - scores if HIGHER_IS_BETTER[compare] else scores


def nearest_two_objects(dist: np.ndarray, names: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The best view of each query and the distance of the best view of any *other* object.

    dist: (Q, V) float distances (inf: not a candidate); names: (V,) object of each view (names or
    any labels, e.g. integer codes).
    Returns best (Q,) int64 view index, d1 (Q,) its distance, d2 (Q,) the nearest view of an object
    other than ``names[best]`` (inf when there is none).
    """
    dist = np.atleast_2d(np.asarray(dist, np.float64))
    names = np.asarray(names)
    best = dist.argmin(axis=1)
    d1 = dist[np.arange(len(dist)), best]
    d2 = np.where(names[None, :] == names[best][:, None], np.inf, dist).min(axis=1)
    return best, d1, d2


def nndr_score(d1: np.ndarray, d2: np.ndarray) -> np.ndarray:
    """s = d1 * r with the nearest-neighbour distance ratio r = d1 / d2 (Lowe 2004; Junior et al. 2017):
    small when the best object is near *and* clearly nearer than the next one.

    d1, d2: (Q,) distances >= 0 with d1 <= d2 (``nearest_two_objects``). r is 1 (no evidence
    either way) when d2 is 0 or not finite (a database of one object). Returns (Q,) float64.
    """
    d1 = np.asarray(d1, np.float64)
    d2 = np.asarray(d2, np.float64)
    ok = np.isfinite(d2) & (d2 > 0)
    r = np.divide(d1, d2, out=np.ones_like(d1), where=ok)
    return d1 * r


def object_distances(dist: np.ndarray, objects: np.ndarray, n_objects: int) -> np.ndarray:
    """(Q, O) each object's best (lowest) view distance per query row.

    dist: (Q, V) or (V,) distances (inf: not a candidate); objects: (V,) int codes in [0, n_objects).
    Objects without a view are inf.
    """
    dist = np.atleast_2d(np.asarray(dist, np.float64))
    objects = np.asarray(objects, np.int64)
    out = np.full((len(dist), int(n_objects)), np.inf)
    if objects.size == 0:
        return out
    order = np.argsort(objects, kind="stable")  # views grouped by object: one O(V) pass per row
    present, starts = np.unique(objects[order], return_index=True)
    out[:, present] = np.minimum.reduceat(dist[:, order], starts, axis=1)
    return out


def cohort_score(objdist: np.ndarray, best: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The best object's distance over the mean best distance of every *other* object (the database's
    objects as the cohort of test normalisation, Auckenthaler et al. 2000; the ratio form of it): a
    query far from every object, as clutter and new light make it, is judged against how far the
    others lie, not on an absolute scale.

    objdist: (Q, O) per-object distances >= 0 (``object_distances``; inf: no candidate); best: (Q,)
    the chosen object of each row (default its nearest). Returns best (Q,) int64 and the score (Q,)
    float64: 1 (no evidence either way) when no other object is finite or their mean is 0; inf
    when the row has no candidate at all.
    """
    objdist = np.atleast_2d(np.asarray(objdist, np.float64))
    rows = np.arange(len(objdist))
    best = objdist.argmin(axis=1) if best is None else np.asarray(best, np.int64)
    d1 = objdist[rows, best]
    others = np.isfinite(objdist)
    others[rows, best] = False
    n = others.sum(axis=1)
    mean = np.divide(np.where(others, objdist, 0.0).sum(axis=1), n, out=np.zeros(len(n)), where=n > 0)
    score = np.divide(d1, mean, out=np.ones(len(d1)), where=mean > 0)
    return best.astype(np.int64), np.where(np.isfinite(d1), score, np.inf)


def per_object_thresholds(score: np.ndarray, correct: np.ndarray, known: np.ndarray, objects: np.ndarray,
                          n_objects: int, shrink: float = PER_OBJECT_SHRINK) -> tuple[np.ndarray, float]:
    """Class-conditional open-set thresholds (accept score <= t[object named]): each object's own F1
    maximum over the calibration queries that named it, shrunk to the global one.

    score, correct, known: (N,) the open-set queries (``open_set_queries``: score of the named object,
    named rightly, a known query); objects: (N,) int the object each query named; shrink: m >= 0.
    t_o = (n_o t_o' + m t) / (n_o + m), t the global threshold (``open_set_f1_threshold`` of all
    queries), t_o' the same over the n_o queries naming o (known and unknown); an object that named no
    known query rightly keeps t. So an object whose right matches lie close and whose wrong ones lie
    near them is strict, one with widely spread right matches loose, and one seen rarely stays near t.
    Returns (O,) float64 thresholds and t.
    """
    score, correct = np.asarray(score, np.float64), np.asarray(correct, bool)
    known, objects = np.asarray(known, bool), np.asarray(objects, np.int64)
    t = open_set_f1_threshold(score, correct, int(known.sum()))
    out = np.full(int(n_objects), t)
    for o in range(int(n_objects)):
        mine = objects == o
        if not (mine & correct).any() or not np.isfinite(t):
            continue
        own = open_set_f1_threshold(score[mine], correct[mine], int((mine & known).sum()))
        n = int(mine.sum())
        if np.isfinite(own):
            out[o] = (n * own + shrink * t) / (n + shrink)
    return out, t


def keypoint_ranking(dist: np.ndarray, inliers: np.ndarray, weight: float) -> np.ndarray:
    """(V,) d - w ln(1 + n): the views' colour distances less a bonus for their keypoint inliers
    (lower is better). dist: (V,) distances >= 0; inliers: (V,) RANSAC homography inliers >= 0
    (0 for views not verified); weight: w >= 0. The logarithm lets the first inliers count most: a
    few agreeing keypoints already single out a textured object among same-coloured ones."""
    return np.asarray(dist, np.float64) - float(weight) * np.log1p(np.asarray(inliers, np.float64))


def view_scenes(sources: np.ndarray) -> np.ndarray:
    """(V,) the frame file of each view's source (``path#[labels]`` for an object cut out of a scene):
    views of one scene share it; views of their own files each have their own."""
    return np.array([str(s).split("#", 1)[0] for s in sources])


def color_hist_threshold(hists: np.ndarray, names: np.ndarray, compare: str) -> float:
    """The ``compare`` score threshold maximising the F1 of naming each view by its best other view
    (as ``fpfh-hue``'s), on the score's own scale: the default calibration. The queries are
    ``calibration_queries(names)`` (every view up to ``CALIBRATION_QUERY_VIEWS``), each against all.

    (``open_set_threshold`` also counts each view as an unknown object; on mosd it rejected 98 % of
    dev's unknown objects but halved recall: dev identity F1 0.400 against 0.531, bench_hough2d.)"""
    if len(names) < 2:
        return float("inf") if not HIGHER_IS_BETTER[compare] else float("-inf")
    names = np.asarray(names)
    h = np.asarray(hists, np.float64)
    queries = calibration_queries(names)
    best, nearest = nearest_other(lambda i: _as_distance(compare_hist_many(h[i], h, compare), compare), queries)
    t = f1_threshold(nearest, names[best] == names[queries])
    return -t if HIGHER_IS_BETTER[compare] else t


def open_set_threshold(hists: np.ndarray, names: np.ndarray, compare: str,
                       scenes: np.ndarray | None = None, score: str = "distance") -> float:
    """The unknown-score threshold maximising open-set identity F1 (accept score <= t; for
    ``score="distance"`` on the comparison's own scale, a similarity accepted at >= t).

    Every query view (``calibration_queries(names)``, all of them up to that bound) counts twice:
    as a *known* object, named by its best view of another scene (leave one scene out: ``scenes``
    (V,), default every view its own), and as an *unknown* one, matched against the views of the
    other objects and of the other scenes only (leave its object and its scene out: a new object
    comes in a new scene; any name it gets is a false positive). Known and unknown queries weigh
    alike, the neutral prior when the share of new objects in a scene is not known.

    score: "distance" (the best score) or "nndr" (``nndr_score`` of the two nearest objects'
    distances, ``_positive_distance``). Deterministic: the same database gives the same threshold.
    """
    if score not in UNKNOWN_SCORES:
        raise ValueError(f"score must be one of {', '.join(UNKNOWN_SCORES)}, not {score!r}")
    higher = HIGHER_IS_BETTER[compare] and score == "distance"
    if len(names) < 2:
        return float("-inf") if higher else float("inf")
    q = open_set_queries(hists, names, compare, scenes)
    d = q["score"][score]
    t = open_set_f1_threshold(d, q["correct"], int(len(d) // 2))
    # back on the comparison's scale: a distance 1 - s of a similarity s
    return 1.0 - t if higher else t


def open_set_f1_threshold(score: np.ndarray, correct: np.ndarray, n_relevant: float,
                          weights: np.ndarray | None = None) -> float:
    """The F1-maximising acceptance threshold (accept score <= t) of open-set queries, halfway to the
    next larger score (as ``thresholds.f1_threshold``); inf when no query is rightly accepted.

    score: (N,) float; correct: (N,) bool a query named rightly; n_relevant: the known queries (their
    summed weight with ``weights``, (N,) >= 0, e.g. to weigh more known than unknown queries alike)."""
    score = np.asarray(score, np.float64)
    found = best_f1_threshold(score, correct, n_relevant, weights=weights)
    t = found["threshold"]
    if found["tp"] == 0 or not np.isfinite(t):
        return float("inf")
    above = score[score > t]
    return float((t + above.min()) / 2) if len(above) else float(t)


def open_set_queries(hists: np.ndarray, names: np.ndarray, compare: str,
                     scenes: np.ndarray | None = None) -> dict[str, np.ndarray | dict[str, np.ndarray]]:
    """The open-set calibration's queries (``open_set_threshold``): each query view
    (``calibration_queries``) once known (leave its scene out), once unknown (leave its object and
    its scene out).

    hists: (V, D) histograms; names, scenes: (V,) (scenes default every view its own).
    Returns ``known`` (2Q,) bool (the first Q are the known queries), ``correct`` (2Q,) bool (a known
    query whose best view is of its object), ``object`` (2Q,) int64 the code (``np.unique(names)``
    order) of the object each query's best view shows, ``query`` (2Q,) int64 its view, and ``score``
    {"distance", "nndr", "cohort"} -> (2Q,) float64 the unknown scores on the positive-distance scale
    (``_positive_distance``); Q the query count.
    """
    h = np.asarray(hists, np.float64)
    objects = np.unique(np.asarray(names, str), return_inverse=True)[1]  # integer codes: cheap to compare
    n_objects = int(objects.max()) + 1 if len(objects) else 0
    places = (np.arange(len(h)) if scenes is None else np.unique(np.asarray(scenes, str), return_inverse=True)[1])
    queries = calibration_queries(np.asarray(names, str))
    n = len(queries)
    d1, d2, cohort = (np.empty(2 * n) for _ in range(3))
    named = np.empty(2 * n, np.int64)
    for j, i in enumerate(queries):  # one row of distances at a time: O(V) memory at any size
        dist = _positive_distance(compare_hist_many(h[i], h, compare), compare)
        same_scene = places == places[i]
        # known: leave its scene out; unknown: leave its object too
        for k, out in ((j, same_scene), (n + j, same_scene | (objects == objects[i]))):
            objdist = object_distances(np.where(out, np.inf, dist), objects, n_objects)
            best, first, second = nearest_two_objects(objdist, np.arange(n_objects))
            named[k], d1[k], d2[k] = best[0], first[0], second[0]
            cohort[k] = cohort_score(objdist, best)[1][0]
    correct = np.r_[(named[:n] == objects[queries]) & np.isfinite(d1[:n]), np.zeros(n, bool)]
    return {"known": np.r_[np.ones(n, bool), np.zeros(n, bool)], "correct": correct, "object": named,
            "query": np.r_[queries, queries].astype(np.int64),
            "score": {"distance": d1, "nndr": nndr_score(d1, d2), "cohort": cohort}}


def calibrate_color_hist(models: ModelViews) -> dict:
    """``color_hist_<compare>`` (closed-set distance) thresholds of all four comparisons and, for the
    default comparison, the open-set thresholds of ``nndr_score`` and ``cohort_score``
    (``color_hist_<compare>_nndr`` / ``_cohort``) and their per-object ones (``..._per_object``:
    {object name: threshold}, ``per_object_thresholds``), for the database's ``/stats``: all from one
    set of open-set queries. (The other comparisons' open-set thresholds are calibrated when a
    pipeline asks for them: each costs about as much as a closed-set one, 2,000 query rows against
    every view.)"""
    h = models.descriptors["hs_hist"]
    out = {f"color_hist_{c}": color_hist_threshold(h, models.names, c) for c in COMPARES}
    default = ColorHistConfig().compare
    if len(models.names) < 2:
        out |= {f"color_hist_{default}_{s}": float("inf") for s in ("nndr", "cohort")}
        return out
    q = open_set_queries(h, models.names, default, view_scenes(models.sources))
    object_names = np.unique(np.asarray(models.names, str))
    for score in ("nndr", "cohort"):
        t_obj, t = per_object_thresholds(q["score"][score], q["correct"], q["known"], q["object"], len(object_names))
        out[f"color_hist_{default}_{score}"] = t
        out[f"color_hist_{default}_{score}_per_object"] = {str(o): float(x) for o, x in zip(object_names, t_obj)}
    return out


class ColorHistPipeline:
    """Name each object by the database view with the most similar H-S histogram."""

    def __init__(self, models: ModelViews, config: ColorHistConfig | None = None,
                 describe: DescribeConfig | None = None) -> None:
        self.models = models
        self.cfg = cfg = config or ColorHistConfig()
        if cfg.compare not in HIGHER_IS_BETTER:
            raise InputError(f"[color_hist] compare must be one of {', '.join(COMPARES)}, not {cfg.compare!r}")
        if cfg.unknown not in UNKNOWN_SCORES:
            raise InputError(f"[color_hist] unknown must be one of {', '.join(UNKNOWN_SCORES)}, not {cfg.unknown!r}")
        if not (np.isfinite(cfg.keypoint_weight) and cfg.keypoint_weight >= 0):
            raise InputError(f"[color_hist] keypoint_weight must be a number >= 0, not {cfg.keypoint_weight!r}")
        if cfg.keypoints not in KEYPOINT_KINDS:
            raise InputError(f"[color_hist] keypoints must be one of {', '.join(KEYPOINT_KINDS)}, "
                             f"not {cfg.keypoints!r}")
        if cfg.calibration not in CALIBRATIONS:
            raise InputError(f"[color_hist] calibration must be one of {', '.join(CALIBRATIONS)}, "
                             f"not {cfg.calibration!r}")
        self.hists = np.asarray(models.descriptors["hs_hist"], np.float64)  # converted once
        self.object_names, self.objects = np.unique(np.asarray(models.names, str), return_inverse=True)
        self.keypoints = None
        if cfg.keypoints != "none":
            from kinrec.recognize.keypoints import OrbPipeline, SiftPipeline, object_keypoints

            if cfg.keypoints not in models.descriptors:
                raise InputError(f"the database has no {cfg.keypoints} keypoints, which color-hist's keypoints = "
                                 f"{cfg.keypoints!r} needs (train with --methods {cfg.keypoints})")
            self.keypoints = (OrbPipeline if cfg.keypoints == "orb" else SiftPipeline)(models)
            self._object_keypoints = object_keypoints
        open_set = cfg.unknown != "distance"
        key = f"color_hist_{cfg.compare}" + (f"_{cfg.unknown}" if open_set else "")
        if cfg.threshold is not None:
            self.threshold = float(cfg.threshold)
        elif key in models.stats:
            self.threshold = float(models.stats[key])
        elif open_set:  # a database calibrated before this score: calibrated here, once
            self.threshold = open_set_threshold(self.hists, models.names, cfg.compare,
                                                view_scenes(models.sources), cfg.unknown)
        else:
            self.threshold = color_hist_threshold(self.hists, models.names, cfg.compare)
        # (O,) the threshold of the object named: the global one unless per-object calibration
        self.object_thresholds = np.full(len(self.object_names), self.threshold)
        self.note = ""
        if cfg.calibration == "per-object" and open_set and cfg.threshold is None:
            stored = models.stats.get(f"{key}_per_object")
            if isinstance(stored, dict):
                self.object_thresholds = np.array([float(stored.get(str(o), self.threshold))
                                                   for o in self.object_names])
            else:
                self.note = (f"the database holds no per-object color-hist thresholds ({key}_per_object; "
                             "trained by an older kinrec): the global threshold applies; re-train to store them")
                warnings.warn(self.note, stacklevel=2)
        self.describe = describe or DescribeConfig()

    def recognize(self, objects: list[ObjectDescription], scene: SceneContext | None = None) -> list[Detection]:
        cfg, m = self.cfg, self.models
        higher = HIGHER_IS_BETTER[cfg.compare]
        dets: list[Detection] = []
        for i, obj in enumerate(objects):
            t0 = time.perf_counter()
            img = scene_image_object(obj, scene)
            t1 = time.perf_counter()
            colors = np.zeros((0, 3), np.uint8) if img.colors is None else img.colors
            hist = hs_histogram(colors).ravel()
            scores = compare_hist_many(hist, self.hists, cfg.compare)
            dist = _as_distance(scores, cfg.compare)
            pos = _positive_distance(scores, cfg.compare)
            rank = dist
            if self.keypoints is not None:
                inliers = self.keypoints.inliers(*self._object_keypoints(img, cfg.keypoints))
                rank = keypoint_ranking(pos, inliers, cfg.keypoint_weight)
            # rank by similarity (higher better): the negated distance
            hyps = top_hypotheses(m, -rank, cfg.k, distance=dist)
            for h in hyps:
                h.score = float(scores[h.view_id])
            best = hyps[0]
            score = float(best.score)
            named = self.objects[best.view_id]
            if cfg.unknown == "nndr":
                # the chosen view's distance against the nearest view of any other object (ratio > 1
                # when keypoints overruled the colours: a weaker claim)
                d1 = pos[best.view_id]
                d2 = pos[self.objects != named].min(initial=np.inf)
                score = float(nndr_score(np.array([d1]), np.array([d2]))[0])
            elif cfg.unknown == "cohort":
                objdist = object_distances(pos, self.objects, len(self.object_names))
                objdist[0, named] = pos[best.view_id]  # the chosen view (keypoints may prefer another)
                score = float(cohort_score(objdist, np.array([named]))[1][0])
            if cfg.unknown != "distance":
                accept = score <= self.object_thresholds[named]
                higher = False
            else:
                accept = (score >= self.threshold) if higher else (score <= self.threshold)
            # Confidence in [0, 1], higher = better, of the score the rule reads: the similarity
            # itself, or 1 - distance (1 / (1 + chi-square), unbounded).
            conf = score if higher else 1.0 - score
            if cfg.compare == "chisqr":
                conf = 1.0 / (1.0 + score)
            det = Detection(index=i, name=UNKNOWN, distance=float(best.distance),
                            confidence=float(np.clip(conf, 0.0, 1.0)), centroid=obj.centroid, size=obj.size,
                            hypotheses=hyps)
            if accept:
                det.accept(best)
            t2 = time.perf_counter()
            det.ms = {"projection": (t1 - t0) * 1e3, "classification": (t2 - t1) * 1e3}
            dets.append(det)
        return dets


def _keypoint_descriptors(config: ColorHistConfig) -> tuple[str, ...]:
    """``Method.config_descriptors``: the re-ranking's keypoints (``keypoints = "orb"`` reads ``orb``)."""
    return () if config.keypoints == "none" else (config.keypoints,)


register(Method(
    name="color-hist", pipeline=ColorHistPipeline, config=ColorHistConfig, table="color_hist",
    descriptors=("hs_hist",), calibrate=calibrate_color_hist, config_descriptors=_keypoint_descriptors,
    summary="H-S colour histogram of the object's image region, OpenCV compareHist (Neves et al.)"))
