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
from kinrec.features._color import hs_histogram
from kinrec.features._color_hist import HIGHER_IS_BETTER, compare_hist_many
from kinrec.recognize.config import DescribeConfig
from kinrec.recognize.description import ObjectDescription
from kinrec.recognize.detection import UNKNOWN, Detection
from kinrec.recognize.hough import scene_image_object
from kinrec.recognize.image_object import top_hypotheses
from kinrec.recognize.registry import Method, SceneContext, register
from kinrec.recognize.thresholds import f1_threshold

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


def color_hist_threshold(hists: np.ndarray, names: np.ndarray, compare: str) -> float:
    """The ``compare`` score threshold maximising the F1 of naming each view by its best other view
    (as ``fpfh-hue``'s), on the score's own scale."""
    if len(names) < 2:
        return float("inf") if not HIGHER_IS_BETTER[compare] else float("-inf")
    h = np.asarray(hists, np.float64)
    dist = np.stack([_as_distance(compare_hist_many(q, h, compare), compare) for q in h])
    np.fill_diagonal(dist, np.inf)
    best = dist.argmin(axis=1)
    t = f1_threshold(dist[np.arange(len(h)), best], names[best] == names)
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
                det.name, det.category, det.color = best.name, best.category, best.color
            t2 = time.perf_counter()
            det.ms = {"projection": (t1 - t0) * 1e3, "classification": (t2 - t1) * 1e3}
            dets.append(det)
        return dets


register(Method(
    name="color-hist", pipeline=ColorHistPipeline, config=ColorHistConfig, table="color_hist",
    descriptors=("hs_hist",), calibrate=calibrate_color_hist,
    summary="H-S colour histogram of the object's image region, OpenCV compareHist (Neves et al.)"))
