"""The 2D colour-histogram pipeline (Neves et al.): each object's region of interest in the RGB image
-> its masked H-S histogram (OpenCV ``calcHist``; database key ``hs_hist``) -> compared with every
database view by one of OpenCV's ``compareHist`` measures (``--compare``) -> the best view names the
object unless its score is past a threshold calibrated at training.

``--compare`` defaults to Bhattacharyya, the best of the four on ``mosd/learn`` (leave one scene
out, ground-truth masks; ``bench/bench_hough2d.py``): 0.908 named, against intersection 0.899,
correlation 0.826 and OpenCV's chi-square 0.743.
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
from kinrec.recognize.thresholds import best_f1_threshold, calibration_queries, f1_threshold

COMPARES = tuple(HIGHER_IS_BETTER)


@dataclass(frozen=True)
class ColorHistConfig:
    """The ``color-hist`` pipeline (Neves et al.). TOML: ``[color_hist]``."""

    compare: str = "bhattacharyya"
    """OpenCV comparison: correlation, chisqr, intersection or bhattacharyya (the best on mosd/learn)."""
    threshold: float | None = None
    """Score past which an object is unknown (a distance above it for chisqr / bhattacharyya, a
    similarity below it for correlation / intersection). None: the database's calibrated
    ``color_hist_<compare>`` (leave-one-view-out F1 maximum)."""
    k: int = 5
    """Hypotheses (distinct objects) reported, best first."""


def _as_distance(scores: np.ndarray, compare: str) -> np.ndarray:
    """Scores turned into 'lower is better' (similarities negated)."""
    return -scores if HIGHER_IS_BETTER[compare] else scores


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
    best = np.empty(len(queries), np.int64)
    nearest = np.empty(len(queries))
    for j, i in enumerate(queries):  # one row of scores at a time: O(V) memory at any size
        dist = _as_distance(compare_hist_rows(h[i], h, compare), compare)
        dist[i] = np.inf
        best[j] = int(dist.argmin())
        nearest[j] = dist[best[j]]
    t = f1_threshold(nearest, names[best] == names[queries])
    return -t if HIGHER_IS_BETTER[compare] else t


def open_set_threshold(hists: np.ndarray, names: np.ndarray, compare: str,
                       scenes: np.ndarray | None = None) -> float:
    """The ``compare`` score threshold maximising open-set identity F1, on the score's own scale.

    Every view is a query twice: as a *known* object, named by its best view of another scene
    (leave one scene out: ``scenes`` (V,), default every view its own), and as an *unknown* one,
    matched against the views of the other objects only (leave one object out: any name it gets is
    a false positive). Known and unknown queries weigh alike, the neutral prior when the share of
    new objects in a scene is not known. Not the default: it is stricter than dev needs (see
    ``color_hist_threshold``); ``bench_hough2d`` reports both.
    """
    if len(names) < 2:
        return float("inf") if not HIGHER_IS_BETTER[compare] else float("-inf")
    names = np.asarray(names, str)
    h = np.asarray(hists, np.float64)
    scenes = np.arange(len(h)).astype(str) if scenes is None else np.asarray(scenes, str)
    dist = np.stack([_as_distance(compare_hist_many(q, h, compare), compare) for q in h])
    known_d = np.where(scenes[:, None] == scenes[None, :], np.inf, dist)
    best = known_d.argmin(axis=1)
    d_known = known_d[np.arange(len(h)), best]
    correct = (names[best] == names) & np.isfinite(d_known)
    d_unknown = np.where(names[:, None] == names[None, :], np.inf, dist).min(axis=1)
    d = np.r_[d_known, d_unknown]
    found = best_f1_threshold(d, np.r_[correct, np.zeros(len(h), bool)], int(len(h)))
    t = found["threshold"]
    if found["tp"] == 0 or not np.isfinite(t):
        t = float("inf")
    else:
        above = d[d > t]  # halfway to the next larger distance, as ``thresholds.f1_threshold``
        t = float((t + above.min()) / 2) if len(above) else float(t)
    return -t if HIGHER_IS_BETTER[compare] else t


def calibrate_color_hist(models: ModelViews) -> dict:
    """``color_hist_<compare>`` thresholds of all four comparisons, for the database's ``/stats``."""
    h = models.descriptors["hs_hist"]
    return {f"color_hist_{c}": color_hist_threshold(h, models.names, c) for c in COMPARES}


class ColorHistPipeline:
    """Name each object by the database view with the most similar H-S histogram."""

    def __init__(self, models: ModelViews, config: ColorHistConfig | None = None,
                 describe: DescribeConfig | None = None) -> None:
        self.models = models
        self.cfg = cfg = config or ColorHistConfig()
        if cfg.compare not in HIGHER_IS_BETTER:
            raise InputError(f"--compare must be one of {', '.join(COMPARES)}, not {cfg.compare!r}")
        self.hists = np.asarray(models.descriptors["hs_hist"], np.float64)  # converted once
        key = f"color_hist_{cfg.compare}"
        if cfg.threshold is not None:
            self.threshold = float(cfg.threshold)
        elif key in models.stats:
            self.threshold = float(models.stats[key])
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
            # rank by similarity (higher better): the negated distance
            hyps = top_hypotheses(m, -dist, cfg.k, distance=dist)
            for h in hyps:
                h.score = float(scores[h.view_id])
            best = hyps[0]
            score = float(best.score)
            # Confidence in [0, 1], higher = better: the similarity itself, or 1 - distance.
            conf = score if higher else 1.0 - score
            if cfg.compare == "chisqr":
                conf = 1.0 / (1.0 + score)
            det = Detection(index=i, name=UNKNOWN, distance=float(best.distance),
                            confidence=float(np.clip(conf, 0.0, 1.0)), centroid=obj.centroid, size=obj.size,
                            hypotheses=hyps)
            if (score >= self.threshold) if higher else (score <= self.threshold):
                det.accept(best)
            t2 = time.perf_counter()
            det.ms = {"projection": (t1 - t0) * 1e3, "classification": (t2 - t1) * 1e3}
            dets.append(det)
        return dets


register(Method(
    name="color-hist", pipeline=ColorHistPipeline, config=ColorHistConfig, table="color_hist",
    descriptors=("hs_hist",), calibrate=calibrate_color_hist,
    summary="H-S colour histogram of the object's image region, OpenCV compareHist (Neves et al.)"))
