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

Keypoints (``keypoints = "orb"`` or ``"sift"``, off by default): the views are ranked by
d - w ln(1 + n), n the view's RANSAC homography inliers (``kinrec.recognize.keypoints``): two
objects of one colour (white mugs and bowls) are told apart by their texture. On mosd/learn (leave
one scene out, ground-truth masks) ORB at w = 0.1 names 0.928 of the fully visible objects against
0.884 by the histogram alone (every w from 0.05 to 1 >= 0.913), at ORB's cost per object.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from kinrec.db.views import ModelViews
from kinrec.errors import InputError
from kinrec.features import HIGHER_IS_BETTER, compare_hist_many, hs_histogram
from kinrec.recognize.calibration import compare_hist_rows
from kinrec.recognize.config import DescribeConfig
from kinrec.recognize.description import ObjectDescription
from kinrec.recognize.detection import UNKNOWN, Detection
from kinrec.recognize.hough import scene_image_object
from kinrec.recognize.image_object import top_hypotheses
from kinrec.recognize.registry import Method, SceneContext, register
from kinrec.recognize.thresholds import best_f1_threshold, calibration_queries, f1_threshold, nearest_other

COMPARES = tuple(HIGHER_IS_BETTER)
KEYPOINT_KINDS = ("none", "orb", "sift")
UNKNOWN_SCORES = ("nndr", "distance")
"""``--unknown``: "nndr" the distance times the nearest-neighbour distance ratio, with its open-set
threshold (the default); "distance" the best distance alone, with the closed-set threshold
(``color_hist_threshold``; kinrec before issue 9's second pass)."""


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
    ``color_hist_<compare>_nndr``; the better known/unknown separation on mosd/learn) or
    "distance" (the best score alone, closed-set threshold ``color_hist_<compare>``)."""
    keypoints: str = "none"
    """Keypoints that re-rank the views (``keypoint_ranking``): "none", "orb" or "sift" (the
    database must hold them: ``kinrec train`` stores both). ORB with ``keypoint_weight`` 0.1 named
    the most on mosd/learn; off by default for the 2 ms budget of the histogram alone."""
    keypoint_weight: float = 0.1
    """w of d - w ln(1 + inliers): chosen on mosd/learn (0.05-0.1 best for ORB, any of 0.05-1 for
    SIFT; ``bench/bench_hough2d.py``)."""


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
    best, nearest = nearest_other(lambda i: _as_distance(compare_hist_rows(h[i], h, compare), compare), queries)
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
    found = best_f1_threshold(d, q["correct"], int(len(d) // 2))
    t = found["threshold"]
    if found["tp"] == 0 or not np.isfinite(t):
        t = float("inf")
    else:
        above = d[d > t]  # halfway to the next larger score, as ``thresholds.f1_threshold``
        t = float((t + above.min()) / 2) if len(above) else float(t)
    # back on the comparison's scale: a distance 1 - s of a similarity s
    return 1.0 - t if higher else t


def open_set_queries(hists: np.ndarray, names: np.ndarray, compare: str,
                     scenes: np.ndarray | None = None) -> dict[str, np.ndarray | dict[str, np.ndarray]]:
    """The open-set calibration's queries (``open_set_threshold``): each query view
    (``calibration_queries``) once known (leave its scene out), once unknown (leave its object and
    its scene out).

    hists: (V, D) histograms; names, scenes: (V,) (scenes default every view its own).
    Returns ``known`` (2Q,) bool (the first Q are the known queries), ``correct`` (2Q,) bool (a known
    query whose best view is of its object), and ``score`` {"distance", "nndr"} -> (2Q,) float64 the
    unknown scores on the positive-distance scale (``_positive_distance``); Q the query count.
    """
    h = np.asarray(hists, np.float64)
    objects = np.unique(np.asarray(names, str), return_inverse=True)[1]  # integer codes: cheap to compare
    places = (np.arange(len(h)) if scenes is None else np.unique(np.asarray(scenes, str), return_inverse=True)[1])
    queries = calibration_queries(np.asarray(names, str))
    d_known, d2_known, d_unknown, d2_unknown = (np.empty(len(queries)) for _ in range(4))
    correct = np.empty(len(queries), bool)
    for j, i in enumerate(queries):  # one row of distances at a time: O(V) memory at any size
        dist = _positive_distance(compare_hist_rows(h[i], h, compare), compare)
        same_scene = places == places[i]
        best, d1, d2 = nearest_two_objects(np.where(same_scene, np.inf, dist)[None], objects)
        d_known[j], d2_known[j] = d1[0], d2[0]
        correct[j] = objects[best[0]] == objects[i] and np.isfinite(d1[0])
        _, u1, u2 = nearest_two_objects(np.where(same_scene | (objects == objects[i]), np.inf, dist)[None], objects)
        d_unknown[j], d2_unknown[j] = u1[0], u2[0]
    n = len(queries)
    return {"known": np.r_[np.ones(n, bool), np.zeros(n, bool)],
            "correct": np.r_[correct, np.zeros(n, bool)],
            "score": {"distance": np.r_[d_known, d_unknown],
                      "nndr": np.r_[nndr_score(d_known, d2_known), nndr_score(d_unknown, d2_unknown)]}}


def calibrate_color_hist(models: ModelViews) -> dict:
    """``color_hist_<compare>`` (closed-set distance) thresholds of all four comparisons and the
    default comparison's ``color_hist_<compare>_nndr`` (open-set ``nndr_score``), for the database's
    ``/stats``. (The other comparisons' NNDR thresholds are calibrated when a pipeline asks for them:
    each costs about as much as a closed-set one, 2,000 query rows against every view.)"""
    h = models.descriptors["hs_hist"]
    out = {f"color_hist_{c}": color_hist_threshold(h, models.names, c) for c in COMPARES}
    default = ColorHistConfig().compare
    out[f"color_hist_{default}_nndr"] = open_set_threshold(h, models.names, default, view_scenes(models.sources),
                                                           "nndr")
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
        self.hists = np.asarray(models.descriptors["hs_hist"], np.float64)  # converted once
        self.objects = np.unique(models.names, return_inverse=True)[1]  # (V,) int: cheap to compare
        self.keypoints = None
        if cfg.keypoints != "none":
            from kinrec.recognize.keypoints import OrbPipeline, SiftPipeline, object_keypoints

            if cfg.keypoints not in models.descriptors:
                raise InputError(f"the database has no {cfg.keypoints} keypoints, which color-hist's keypoints = "
                                 f"{cfg.keypoints!r} needs (train with --methods {cfg.keypoints})")
            self.keypoints = (OrbPipeline if cfg.keypoints == "orb" else SiftPipeline)(models)
            self._object_keypoints = object_keypoints
        key = f"color_hist_{cfg.compare}" + ("_nndr" if cfg.unknown == "nndr" else "")
        if cfg.threshold is not None:
            self.threshold = float(cfg.threshold)
        elif key in models.stats:
            self.threshold = float(models.stats[key])
        elif cfg.unknown == "nndr":  # a database calibrated before the NNDR score: calibrated here, once
            self.threshold = open_set_threshold(self.hists, models.names, cfg.compare,
                                                view_scenes(models.sources), "nndr")
        else:
            self.threshold = color_hist_threshold(self.hists, models.names, cfg.compare)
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
            if cfg.unknown == "nndr":
                # the chosen view's distance against the nearest view of any other object (ratio > 1
                # when keypoints overruled the colours: a weaker claim)
                d1 = pos[best.view_id]
                d2 = pos[self.objects != self.objects[best.view_id]].min(initial=np.inf)
                score = float(nndr_score(np.array([d1]), np.array([d2]))[0])
                accept = score <= self.threshold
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


register(Method(
    name="color-hist", pipeline=ColorHistPipeline, config=ColorHistConfig, table="color_hist",
    descriptors=("hs_hist",), calibrate=calibrate_color_hist,
    summary="H-S colour histogram of the object's image region, OpenCV compareHist (Neves et al.)"))
