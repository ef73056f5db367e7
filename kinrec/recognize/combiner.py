"""The fused recogniser's evidence and its learned combiner: one calibrated probability per candidate
name, plus the probability that the object is none of them (unknown).

Evidence. For one query object and every database view, each *channel* gives a score, lower =
more alike (similarities are negated):

==================  ====================================================================  ===============
channel             score                                                                 database key
==================  ====================================================================  ===============
``vfh``             chi-square of the VFH histograms (Rusu et al. 2010)                   ``vfh``
``fpfh_hue``        chi-square of FPFH + hue (RoboCup thesis)                             ``fpfh_hue``
``hs_bhattacharyya``  OpenCV ``compareHist`` of the H-S histograms (Neves et al.), one       ``hs_hist``
``hs_chisqr``       channel per comparison (the four of OpenCV)
``hs_correlation``
``hs_intersection``
``hough``           - w_HS, the Hough-spectrum fitness (Mateo Sanguino & Ponce Gomez)      ``hough_spectrum``
``color_spectrum``  - w_CS, the colour-spectrum fitness (same paper)                      ``color_spectrum``
==================  ====================================================================  ===============

Per candidate name the features are, for every channel, the name's best (lowest) score over its
views and its margin to the best score of any other name; the share of the VFH k nearest views
that carry the name (the category vote of the grasping paper, per instance); and the object's
width and height against the name's largest view (log ratios: the size constraint as a number).
Candidates are the few best names of each channel.

Combiner. Gradient-boosted trees (scikit-learn ``GradientBoostingClassifier``, ``random_state``
fixed: deterministic) of "this candidate is the object's name" on the standardised features
(``MODEL``; a logistic regression, version 2's model, is the other choice). It is learned from the
database itself, as the thresholds are (``kinrec.recognize.calibration``): every view is a query
against the views of the *other scenes* (leave-one-scene-out; views without a scene, e.g. object
folders, leave only themselves out), once with its own object in the database (known) and once
with every view of its object removed (what an unknown object sees); the rows are weighted so the
unknown queries make a stated share of them (``UNKNOWN_SHARE``, the prior the probabilities assume,
chosen on mosd/learn). A calibration stage (Platt 1999: a sigmoid of the model's score) makes the
top candidate's probability p_top match how often it is right; it is fitted on *cross-fitted*
scores (``CROSS_FOLDS`` groups of query scenes, scikit-learn ``GroupKFold``: each row scored by a
model fitted without its own scene's rows; boosted trees scored on their own training rows are far
too sure), the final model on all rows. The other candidates share at most 1 - p_top and
P(unknown) is the rest.

The stored form (``Combiner.to_stats``) is plain JSON in the database's ``/stats``: the feature
names, means, scales, the trees (each node's feature, threshold, children and value) or the
coefficients, the calibration, version and the scikit-learn version that fitted it — no pickle;
applying it is a few array look-ups per tree (no scikit-learn needed at recognition).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from kinrec.db.views import ModelViews
from kinrec.features import chi_square_many, compare_hist_many
from kinrec.features._hough import spectrum_fitness
from kinrec.recognize.thresholds import best_f1_threshold, calibration_queries

__all__ = ["CHANNELS", "COMBINER_VERSION", "UNKNOWN_SHARE", "Combiner", "Evidence", "EvidenceModel", "Tree",
           "cross_fitted_scores", "fit_combiner", "fit_rows", "training_evidence"]

COMBINER_VERSION = 3
"""Bumped whenever the features or the model change: a stored combiner of another version is
refitted (3: boosted trees with cross-fitted calibration; 2: logistic regression, Platt-scaled on
its own training rows)."""

CHANNELS: dict[str, str] = {
    "vfh": "vfh", "fpfh_hue": "fpfh_hue",
    "hs_bhattacharyya": "hs_hist", "hs_chisqr": "hs_hist", "hs_correlation": "hs_hist",
    "hs_intersection": "hs_hist",
    "hough": "hough_spectrum", "color_spectrum": "color_spectrum",
}
"""Evidence channel -> the database descriptor key it compares."""

CANDIDATE_CHANNELS = ("vfh", "fpfh_hue", "hs_bhattacharyya", "hough")
"""Channels whose best names become candidates (one shape, one shape + colour, one colour, one 2D
contour: the four families)."""

PER_CHANNEL = 3
"""Best names per candidate channel: the true name is among the top three of some channel for
nearly every known learn view (more only adds easy negatives)."""

VOTE_K = 9
"""VFH nearest views whose names vote (the grasping paper's k, nine)."""

_FAR = 10.0
"""Margin / log-ratio clip: a name missing from a channel counts as this far."""


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.clip(z, -500, 500)))


def _log1p_clip(x: np.ndarray) -> np.ndarray:
    return np.log1p(np.clip(x, 0.0, 1e6))


@dataclass(frozen=True)
class Evidence:
    """One object's candidates and their features.

    names: (C,) str candidate names; views: (C,) int each candidate's best VFH view (for its pose);
    features: (C, F) float64, columns as ``EvidenceModel.feature_names``.
    """

    names: np.ndarray
    views: np.ndarray
    features: np.ndarray


class EvidenceModel:
    """The database side of the evidence: descriptor matrices (float64, converted once), the views'
    names and sizes; ``evidence`` scores one object against the allowed views.

    Args:
        models: the database views.
        channels: evidence channels to use (default: every channel whose descriptor ``models``
            holds with some non-zero row).
    """

    def __init__(self, models: ModelViews, channels: Sequence[str] | None = None) -> None:
        if channels is None:
            channels = [c for c, key in CHANNELS.items()
                        if key in models.descriptors and np.asarray(models.descriptors[key]).any()]
        self.channels = tuple(channels)
        self.matrices = {key: np.asarray(models.descriptors[key], np.float64)
                         for key in {CHANNELS[c] for c in self.channels}}
        self.unique_names, self.name_index = np.unique(np.asarray(models.names, str), return_inverse=True)
        self.sizes = np.asarray(models.sizes, np.float64)
        self.feature_names = tuple(
            [f"{c}_{part}" for c in self.channels for part in ("best", "margin")]
            + (["vfh_vote"] if "vfh" in self.channels else []) + ["log_width_ratio", "log_height_ratio"])

    def scores(self, query: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Channel -> (V,) float64 score of the query (its descriptors by database key) against
        every view, lower = more alike (chi-square distances pass through ``log1p``)."""
        out: dict[str, np.ndarray] = {}
        for c in self.channels:
            key = CHANNELS[c]
            q, m = np.asarray(query[key]), self.matrices[key]
            if c in ("vfh", "fpfh_hue"):
                out[c] = _log1p_clip(chi_square_many(q, m))
            elif c == "hs_chisqr":
                out[c] = _log1p_clip(compare_hist_many(q, m, "chisqr"))
            elif c == "hs_bhattacharyya":
                out[c] = compare_hist_many(q, m, "bhattacharyya")
            elif c in ("hs_correlation", "hs_intersection"):
                out[c] = -compare_hist_many(q, m, c[3:])
            elif c == "hough":
                out[c] = -spectrum_fitness(np.asarray(q, np.float64), m)[0]
            elif c == "color_spectrum":
                out[c] = -compare_hist_many(q, m, "correlation")
        return out

    def evidence(self, query: dict[str, np.ndarray], size: np.ndarray, allowed: np.ndarray | None = None,
                 scores: dict[str, np.ndarray] | None = None) -> Evidence:
        """Candidates and features of one object.

        Args:
            query: its descriptors (database key -> (D,) array).
            size: (3,) float [width, depth, height] (m).
            allowed: (V,) bool the views it may be compared with (default: all).
            scores: ``self.scores(query)`` when already computed.

        Returns:
            ``Evidence`` (no candidates when no view is allowed).
        """
        scores = self.scores(query) if scores is None else scores
        n_names = len(self.unique_names)
        allowed = np.ones(len(self.name_index), bool) if allowed is None else allowed
        idx = self.name_index[allowed]
        rows = np.flatnonzero(allowed)
        if not len(rows):
            return Evidence(np.zeros(0, str), np.zeros(0, np.int64), np.zeros((0, len(self.feature_names))))
        best: dict[str, np.ndarray] = {}
        for c, s in scores.items():
            b = np.full(n_names, np.inf)
            np.minimum.at(b, idx, s[allowed])
            best[c] = b
        present = np.isfinite(best[self.channels[0]])
        cands: list[int] = []
        for c in CANDIDATE_CHANNELS:
            if c in best:
                order = np.argsort(best[c], kind="stable")
                cands.extend(int(n) for n in order[:PER_CHANNEL] if present[n])
        if not cands:
            order = np.argsort(best[self.channels[0]], kind="stable")
            cands = [int(n) for n in order[:PER_CHANNEL] if present[n]]
        cands = list(dict.fromkeys(cands))
        cand = np.asarray(cands, np.int64)
        cols = []
        for c in self.channels:
            b = best[c]
            fin = np.where(np.isfinite(b), b, np.inf)
            lo2 = np.partition(fin, 1)[:2] if n_names > 1 else np.array([fin[0], np.inf])
            # best score of any *other* name: the lowest, unless the candidate is the lowest
            other = np.where(fin[cand] <= lo2[0], lo2[1], lo2[0])
            value = fin[cand]
            cols.append(np.where(np.isfinite(value), value, _FAR))
            cols.append(np.clip(np.nan_to_num(value - other, nan=_FAR, posinf=_FAR, neginf=-_FAR), -_FAR, _FAR))
        if "vfh" in scores:
            s = scores["vfh"][rows]
            near = rows[np.argsort(s, kind="stable")[:VOTE_K]]
            cols.append(np.array([(self.name_index[near] == n).mean() for n in cand]))
        size = np.asarray(size, np.float64)
        width, height = np.zeros(len(cand)), np.zeros(len(cand))
        for j, n in enumerate(cand):
            sel = rows[idx == n]
            model = self.sizes[sel].max(axis=0)
            width[j] = np.log(max(size[0], 1e-3) / max(model[0], 1e-3))
            height[j] = np.log(max(size[2], 1e-3) / max(model[2], 1e-3))
        cols += [np.clip(width, -_FAR, _FAR), np.clip(height, -_FAR, _FAR)]
        # each candidate's best VFH view gives its pose (else its best view of the first channel)
        ref = scores["vfh"] if "vfh" in scores else scores[self.channels[0]]
        views = np.array([rows[idx == n][np.argmin(ref[rows[idx == n]])] for n in cand], np.int64)
        return Evidence(self.unique_names[cand], views, np.column_stack(cols))


def _scene_of(models: ModelViews) -> np.ndarray:
    """(V,) int scene id per view: views cut from one scene file share it; a view with no source
    is its own scene."""
    sources = np.asarray(models.sources, str)
    ids = np.unique(sources, return_inverse=True)[1]
    lone = sources == ""
    ids = ids.astype(np.int64)
    ids[lone] = ids.max(initial=0) + 1 + np.arange(int(lone.sum()))
    return ids


def training_evidence(models: ModelViews, evidence: EvidenceModel
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The combiner's stage-1 training rows from the database alone (leave-one-scene-out, see the
    module).

    Returns:
        features (R, F) float64, labels (R,) bool (candidate is the query's name), groups (R,) int
        the query of each row (2 per query view: known, then unknown). The query views are
        ``calibration_queries`` (all of them up to ``CALIBRATION_QUERY_VIEWS``; above, a seeded
        per-object sample, each still against every other scene's views).
    """
    rows = _training_rows(models, evidence)
    f = len(evidence.feature_names)
    if not rows:
        return np.zeros((0, f)), np.zeros(0, bool), np.zeros(0, np.int64)
    return (np.concatenate([r[1].features for r in rows]), np.concatenate([r[2] for r in rows]),
            np.concatenate([np.full(len(r[2]), r[0]) for r in rows]))


def _training_rows(models: ModelViews, evidence: EvidenceModel) -> list[tuple[int, Evidence, np.ndarray]]:
    """(group 2q + pass, evidence, labels) per query and pass (see ``training_evidence``)."""
    scene = _scene_of(models)
    names = np.asarray(models.names, str)
    out = []
    for q in calibration_queries(names).tolist():  # every view up to CALIBRATION_QUERY_VIEWS
        query = {key: models.descriptors[key][q] for key in evidence.matrices}
        scores = evidence.scores(query)
        other_scene = scene != scene[q]
        for g, allowed in enumerate((other_scene, other_scene & (names != names[q]))):
            ev = evidence.evidence(query, models.sizes[q], allowed, scores)
            if len(ev.names):
                out.append((2 * q + g, ev, ev.names == names[q]))
    return out


@dataclass(frozen=True)
class Tree:
    """One fitted regression tree in array form (scikit-learn's ``tree_``): node n splits on
    feature ``feature[n]`` at ``threshold[n]`` (go ``left`` when the float32 value is at most it, as
    ``DecisionTreeRegressor.predict``) unless it is a leaf (``left[n] == -1``), whose output is
    ``value[n]``. All (N,); ``Combiner`` descends all its trees at once."""

    feature: np.ndarray
    threshold: np.ndarray
    left: np.ndarray
    right: np.ndarray
    value: np.ndarray

    def to_stats(self) -> dict:
        return {"feature": self.feature.tolist(), "threshold": self.threshold.tolist(), "left": self.left.tolist(),
                "right": self.right.tolist(), "value": self.value.tolist()}

    @classmethod
    def from_stats(cls, d: dict) -> Tree:
        return cls(feature=np.asarray(d["feature"], np.int64), threshold=np.asarray(d["threshold"], np.float64),
                   left=np.asarray(d["left"], np.int64), right=np.asarray(d["right"], np.int64),
                   value=np.asarray(d["value"], np.float64))

    @classmethod
    def of_sklearn(cls, tree: object) -> Tree:
        """From a fitted ``DecisionTreeRegressor`` (its ``tree_`` arrays)."""
        t = tree.tree_  # type: ignore[attr-defined]
        return cls(feature=t.feature.astype(np.int64), threshold=t.threshold.astype(np.float64),
                   left=t.children_left.astype(np.int64), right=t.children_right.astype(np.int64),
                   value=t.value[:, 0, 0].astype(np.float64))


@dataclass(frozen=True)
class Combiner:
    """A fitted combiner (the stored, pickle-free form): a score z per candidate from its
    standardised features — boosted trees (``model == "boosted"``: ``intercept`` + ``learning_rate``
    x the trees' sum) or a logistic regression (``"logistic"``: ``coef`` . x + ``intercept``) —
    then the calibrated probability of z."""

    channels: tuple[str, ...]
    feature_names: tuple[str, ...]
    mean: np.ndarray
    """(F,) feature means of the training rows."""
    scale: np.ndarray
    """(F,) feature standard deviations (1 where constant)."""
    coef: np.ndarray
    """(F,) logistic coefficients on standardised features (zeros for trees)."""
    intercept: float
    """The logistic intercept, or the trees' initial log-odds."""
    model: str = "logistic"
    trees: tuple[Tree, ...] = ()
    learning_rate: float = 0.0
    calibration: str = "platt"
    """``"platt"``: p = sigmoid(a z + b), (a, b) = ``platt``; ``"isotonic"``: p = the piecewise-linear
    ``isotonic`` curve of z (scikit-learn ``IsotonicRegression``, clipped at its ends)."""
    platt: tuple[float, float] = (1.0, 0.0)
    """(a, b) fitted on each training query's top candidate's cross-fitted score against whether
    it is the right name (Platt 1999): the rows of all candidates make the score rank well, this
    makes the *top* one's probability match how often it is right."""
    isotonic: tuple[tuple[float, ...], tuple[float, ...]] = ((), ())
    """(score knots, probabilities) of the isotonic calibration."""
    accept: float = 0.5
    """The probability at or above which the top name is accepted: the one maximising the identity
    F1 of the training queries' top candidates (their cross-fitted probabilities), weighted by
    ``unknown_share`` (half that F1 in theory: Lipton, Elkan & Naryanaswamy, "Optimal thresholding
    of classifiers to maximize F1", 2014)."""
    unknown_share: float = 0.5
    """The prior the probabilities assume: the share of queries that are unknown objects
    (``UNKNOWN_SHARE``)."""
    version: int = COMBINER_VERSION
    trained_on: str = ""
    """How it was fitted (rows, positives, library versions) for reports."""

    def logits(self, features: np.ndarray) -> np.ndarray:
        """(C,) score z_c of (C, F) candidate features (larger = more likely the name)."""
        x = (np.asarray(features, np.float64) - self.mean) / self.scale
        if self.model == "boosted":
            return self.intercept + self.learning_rate * self._forest_sum(x.astype(np.float32))
        return x @ self.coef + self.intercept

    @functools.cached_property
    def _forest(self) -> tuple[np.ndarray, ...]:
        """The trees' node arrays stacked to (T, N_max) (padding: leaves of value 0), so every tree
        descends at once: one look-up per depth level instead of a Python loop over the trees."""
        n = max((len(t.left) for t in self.trees), default=1)
        feature, left = np.zeros((len(self.trees), n), np.int64), np.full((len(self.trees), n), -1, np.int64)
        threshold, value = np.zeros((len(self.trees), n)), np.zeros((len(self.trees), n))
        right = left.copy()
        for i, t in enumerate(self.trees):
            k = len(t.left)
            feature[i, :k], threshold[i, :k], left[i, :k], right[i, :k], value[i, :k] = (
                np.maximum(t.feature, 0), t.threshold, t.left, t.right, t.value)
        return feature, threshold, left, right, value

    def _forest_sum(self, x: np.ndarray) -> np.ndarray:
        """(R,) the sum over trees of the leaf each row of (R, F) float32 x reaches (``Tree.predict``
        for all trees at once)."""
        feature, threshold, left, right, value = self._forest
        node = np.zeros((len(feature), len(x)), np.int64)
        rows = np.arange(len(x))[None, :]
        while True:
            nl = np.take_along_axis(left, node, axis=1)
            inner = nl >= 0
            if not inner.any():
                return np.take_along_axis(value, node, axis=1).sum(axis=0)
            f = np.take_along_axis(feature, node, axis=1)
            go_left = x[rows, f] <= np.take_along_axis(threshold, node, axis=1)
            node = np.where(inner, np.where(go_left, nl, np.take_along_axis(right, node, axis=1)), node)

    def calibrated(self, z: np.ndarray) -> np.ndarray:
        """(C,) the calibrated probability of scores z (C,)."""
        z = np.asarray(z, np.float64)
        if self.calibration == "isotonic":
            knots, probs = self.isotonic
            return np.interp(z, knots, probs) if len(knots) else np.full(len(z), 0.5)
        a, b = self.platt
        return _sigmoid(a * z + b)

    def probabilities(self, features: np.ndarray) -> np.ndarray:
        """(C,) p_c, the calibrated probability of each candidate's score."""
        return self.calibrated(self.logits(features))

    def name_probabilities(self, features: np.ndarray) -> tuple[np.ndarray, float]:
        """(C,) P(name c) and P(unknown). The most probable candidate keeps its p (the calibration
        makes exactly that number match how often the top name is right; dividing by sum p, as
        version 1 did, took mass from a right top name whenever look-alikes scored high too); the
        others share what is left in proportion to their p (each at most its p);
        P(unknown) = 1 - sum."""
        p = self.probabilities(features)
        if not len(p):
            return p, 1.0
        top = int(np.argmax(p))
        rest = np.delete(p, top)
        room = 1.0 - p[top]
        if rest.sum() > room:
            rest = rest * (room / rest.sum())
        out = np.insert(rest, top, p[top])
        return out, float(max(0.0, 1.0 - out.sum()))

    def to_stats(self) -> dict:
        """JSON-able form for the database's ``/stats``."""
        return {"version": self.version, "channels": list(self.channels), "features": list(self.feature_names),
                "mean": self.mean.tolist(), "scale": self.scale.tolist(), "model": self.model,
                "coef": self.coef.tolist(), "intercept": float(self.intercept),
                "trees": [t.to_stats() for t in self.trees], "learning_rate": float(self.learning_rate),
                "calibration": self.calibration, "platt": [float(v) for v in self.platt],
                "isotonic": [list(self.isotonic[0]), list(self.isotonic[1])],
                "accept": float(self.accept), "unknown_share": float(self.unknown_share),
                "trained_on": self.trained_on}

    @classmethod
    def from_stats(cls, stats: dict) -> Combiner | None:
        """The stored combiner, or None when absent or of another ``COMBINER_VERSION``."""
        if not isinstance(stats, dict) or stats.get("version") != COMBINER_VERSION:
            return None
        iso = stats.get("isotonic", [[], []])
        return cls(channels=tuple(stats["channels"]), feature_names=tuple(stats["features"]),
                   mean=np.asarray(stats["mean"], np.float64), scale=np.asarray(stats["scale"], np.float64),
                   coef=np.asarray(stats["coef"], np.float64), intercept=float(stats["intercept"]),
                   model=str(stats.get("model", "logistic")),
                   trees=tuple(Tree.from_stats(t) for t in stats.get("trees", [])),
                   learning_rate=float(stats.get("learning_rate", 0.0)),
                   calibration=str(stats.get("calibration", "platt")),
                   platt=tuple(float(v) for v in stats.get("platt", (1.0, 0.0))),
                   isotonic=(tuple(float(v) for v in iso[0]), tuple(float(v) for v in iso[1])),
                   accept=float(stats.get("accept", 0.5)),
                   unknown_share=float(stats.get("unknown_share", UNKNOWN_SHARE)), version=int(stats["version"]),
                   trained_on=str(stats.get("trained_on", "")))


REGULARISATION = 1.0
"""Inverse L2 strength C of the logistic regression (scikit-learn's default; standardised features,
thousands of rows: the fit is not sensitive to it on mosd/learn)."""

MODEL = "boosted"
"""The combiner's model: ``"boosted"`` (gradient-boosted trees, ``BOOSTING``) or ``"logistic"``.
Chosen on mosd/learn (GroupKFold of 8 over its scenes, the combiner and its calibration re-learned
inside each fold; bench/results/fused.md): boosted, cross-fitted Platt: identity F1 0.888, ECE 0.048,
known-vs-unknown AUC 0.917, against 0.846, 0.053, 0.852 for version 2's logistic regression (Platt on
its own rows), 0.864, 0.088, 0.852 for it cross-fitted, and 0.813, 0.166, 0.916 for the trees
Platt-scaled on their own rows."""

BOOSTING = {"n_estimators": 100, "max_depth": 3, "learning_rate": 0.1}
"""``GradientBoostingClassifier`` settings (scikit-learn's defaults), chosen on mosd/learn among
(50, 3, 0.1), (100, 3, 0.1), (200, 3, 0.05), (100, 2, 0.1) and (100, 4, 0.1, min_samples_leaf 5):
F1 0.879, 0.888, 0.887, 0.873, 0.872 and ECE 0.060, 0.048, 0.067, 0.070, 0.061 (also subsample 0.8
or 0.5, min_samples_leaf 10, 150 trees with min_samples_leaf 5: ECE 0.067-0.090). The exact-split
``GradientBoostingClassifier`` rather than ``HistGradientBoostingClassifier``: the same model family,
measured 2-3 times faster on these ~1,500 rows (its binning and per-iteration overhead dominate)."""

MIN_BOOSTED_POSITIVES = 50
"""Right-name rows the boosted trees need; a smaller database (a few objects, a few views each)
gets the logistic regression instead: 100 trees of depth 3 over a handful of positives memorise them
(on the 10-view ``samples/train`` database, 7 right-name rows, the trees accepted two table segments
at 0.69 that the regression rejects). mosd/learn's folds hold about 107."""

CALIBRATION = "platt"
"""``"platt"`` or ``"isotonic"`` (both on the cross-fitted top scores). Chosen on mosd/learn: Platt
ECE 0.048 against isotonic's 0.061 at the same F1 (0.888) for the boosted trees."""

CROSS_FOLDS = 5
"""Scene groups of the cross-fitting (``GroupKFold``): each row's calibration score comes from a
model fitted on the other groups' rows. Five (scikit-learn's default k); on mosd/learn 3 gave F1
0.892 ECE 0.054 against 0.888 / 0.048: the fit costs K + 1 model fits (5.2 s CPU with the
leave-one-scene-out rows for mosd/learn's 112 views, against 6.6-7.0 s when the model of all rows
was fitted twice; about 80 s for the 24,000 rows of a database at the ``CALIBRATION_QUERY_VIEWS``
bound, measured on synthetic rows with that extra fit)."""

UNKNOWN_SHARE = 0.1
"""Default prior share of unknown objects among the queries the probabilities are calibrated for.
Every training view is a query twice, once known and once unknown, so the share is a free choice.
Chosen on mosd/learn leave one scene out for version 2 (the logistic combiner re-learned inside
each fold, identity F1 of the held-out views on their ground-truth masks) among 0.02, 0.05, 0.1,
0.15, 0.3 and 0.5: F1 0.830, 0.834, 0.840, 0.823, 0.818, 0.806 and expected calibration error 0.057,
0.073, 0.081, 0.075, 0.106, 0.164; re-checked for the boosted trees (GroupKFold of 8 over learn's
scenes): 0.05, 0.1, 0.3 gave F1 0.879, 0.888, 0.849 and ECE 0.054, 0.048, 0.107.
Version 1 weighed both passes alike (0.5): under-confident wherever most objects are known."""


def _group_weights(groups: np.ndarray, unknown_share: float) -> np.ndarray:
    """(R,) row weights: the unknown-pass queries (odd groups) together weigh ``unknown_share`` of
    all queries, the known-pass ones the rest; every query weighs the same within its pass and its
    rows share its weight (a query with many candidates counts once); mean row weight 1."""
    uniq, inv, counts = np.unique(groups, return_inverse=True, return_counts=True)
    unknown = uniq % 2 == 1
    n_u, n_k = int(unknown.sum()), int((~unknown).sum())
    per_query = np.where(unknown, unknown_share / max(n_u, 1), (1.0 - unknown_share) / max(n_k, 1))
    w = per_query[inv] / counts[inv]
    return w * (len(w) / w.sum())


def _weighted_best_accept(p: np.ndarray, right: np.ndarray, w: np.ndarray, relevant: float) -> float:
    """The probability t (accept p >= t) maximising the weighted identity F1 = 2 TP / (TP + FP +
    relevant) of the training queries' top candidates (p (Q,), right (Q,) bool, w (Q,) weights,
    relevant: the weight of the queries that have a right name; ``best_f1_threshold`` on -p); 0.5
    when none is right."""
    if not right.any():
        return 0.5
    return -best_f1_threshold(-np.asarray(p, np.float64), right, relevant, weights=w)["threshold"]


def fit_combiner(models: ModelViews, channels: Sequence[str] | None = None, *,
                 unknown_share: float = UNKNOWN_SHARE, model: str = MODEL,
                 calibration: str = CALIBRATION) -> Combiner | None:
    """Learn the combiner from ``models`` (leave-one-scene-out evidence, ``training_evidence``),
    its rows weighted so the unknown queries make ``unknown_share`` of them (``_group_weights``),
    its calibration cross-fitted over the query views' scenes (``fit_rows``).

    None when the database cannot teach one (fewer than two objects, or no positive or no
    negative row). Deterministic: fixed ``random_state``, unshuffled ``GroupKFold``.
    """
    if len(np.unique(models.names)) < 2:
        return None
    ev = EvidenceModel(models, channels)
    if not ev.channels:
        return None
    x, y, groups = training_evidence(models, ev)
    return fit_rows(x, y, groups, ev, unknown_share, len(models.names), scenes=_scene_of(models)[groups // 2],
                    model=model, calibration=calibration)


def _score_model(model: str, x: np.ndarray, y: np.ndarray, w: np.ndarray) -> object:
    """A fitted scikit-learn classifier of standardised rows x (R, F) (``decision_function``: z)."""
    if model == "boosted":
        from sklearn.ensemble import GradientBoostingClassifier

        return GradientBoostingClassifier(**BOOSTING, random_state=0).fit(x, y, sample_weight=w)
    if model == "logistic":
        from sklearn.linear_model import LogisticRegression

        return LogisticRegression(C=REGULARISATION, max_iter=2000, random_state=0).fit(x, y, sample_weight=w)
    raise ValueError(f"model must be 'boosted' or 'logistic', not {model!r}")


def cross_fitted_scores(model: str, x: np.ndarray, y: np.ndarray, w: np.ndarray, scenes: np.ndarray,
                        folds: int = CROSS_FOLDS, full: object | None = None) -> np.ndarray:
    """(R,) each row's score by a model fitted without the rows of its query's scene group.

    x (R, F) standardised rows, y (R,) bool, w (R,) weights, scenes (R,) int the query view's
    scene of each row. The scenes are split into ``min(folds, scenes)`` groups (``GroupKFold``,
    unshuffled: deterministic); a group whose complement lacks a positive or a negative row is
    scored by the model of all rows (in-sample, as version 2 did for every row). Fewer than two
    scenes: every row in-sample. ``full``: that model of all rows when the caller has fitted it
    (``_score_model(model, x, y, w)``, the same fit), else fitted here.
    """
    from sklearn.model_selection import GroupKFold

    if full is None:
        full = _score_model(model, x, y, w)
    z = full.decision_function(x)  # type: ignore[attr-defined]
    n_groups = len(np.unique(scenes))
    if n_groups < 2:
        return z
    for train, held in GroupKFold(n_splits=min(folds, n_groups)).split(x, y, scenes):
        if y[train].all() or not y[train].any():
            continue
        z[held] = _score_model(model, x[train], y[train], w[train]).decision_function(x[held])
    return z


def _as_combiner(fitted: object, model: str, evidence: EvidenceModel, mean: np.ndarray, scale: np.ndarray,
                 x: np.ndarray) -> Combiner:
    """The stored form of a fitted scikit-learn model (trees: each stage's regression tree and the
    initial log-odds, recovered as decision_function minus the trees' sum on the training rows)."""
    if model == "boosted":
        trees = tuple(Tree.of_sklearn(t) for t in fitted.estimators_[:, 0])  # type: ignore[attr-defined]
        rate = float(fitted.learning_rate)  # type: ignore[attr-defined]
        out = Combiner(channels=evidence.channels, feature_names=evidence.feature_names, mean=mean, scale=scale,
                       coef=np.zeros(len(mean)), intercept=0.0, model=model, trees=trees, learning_rate=rate)
        probe = x[:1] * scale + mean  # a training row, unstandardised as logits() takes it
        init = float(fitted.decision_function(x[:1])[0] - out.logits(probe)[0])  # type: ignore[attr-defined]
        return dataclasses.replace(out, intercept=init)
    return Combiner(channels=evidence.channels, feature_names=evidence.feature_names, mean=mean, scale=scale,
                    coef=fitted.coef_.ravel().astype(np.float64),  # type: ignore[attr-defined]
                    intercept=float(fitted.intercept_[0]), model=model)  # type: ignore[attr-defined]


def fit_rows(x: np.ndarray, y: np.ndarray, groups: np.ndarray, evidence: EvidenceModel,
             unknown_share: float = UNKNOWN_SHARE, n_views: int = 0, *, scenes: np.ndarray | None = None,
             model: str = MODEL, calibration: str = CALIBRATION, cross_fit: bool = True) -> Combiner | None:
    """``fit_combiner`` on rows already made (``training_evidence``): one set of rows serves several
    settings (bench/bench_fused.py chooses them so). ``scenes`` (R,): each row's query scene for the
    cross-fitting (None: every query its own scene); ``cross_fit=False`` calibrates on the final
    model's own training rows (version 2, for comparison). ``"boosted"`` with fewer than
    ``MIN_BOOSTED_POSITIVES`` right-name rows fits ``"logistic"``. None without a positive and a
    negative row."""
    import sklearn
    from sklearn.linear_model import LogisticRegression

    if not 0.0 < unknown_share < 1.0:
        raise ValueError(f"unknown_share must be in (0, 1), not {unknown_share}")
    if calibration not in ("platt", "isotonic"):
        raise ValueError(f"calibration must be 'platt' or 'isotonic', not {calibration!r}")
    if len(y) == 0 or y.all() or not y.any():
        return None
    if model == "boosted" and int(y.sum()) < MIN_BOOSTED_POSITIVES:
        model = "logistic"
    mean = x.mean(axis=0)
    scale = x.std(axis=0)
    scale[scale < 1e-12] = 1.0
    xs = (x - mean) / scale
    w = _group_weights(groups, unknown_share)
    final = _score_model(model, xs, y, w)
    stage1 = _as_combiner(final, model, evidence, mean, scale, xs)
    scenes = groups // 2 if scenes is None else np.asarray(scenes)
    z = cross_fitted_scores(model, xs, y, w, scenes, full=final) if cross_fit else stage1.logits(x)
    # calibration: each query's top candidate (by its cross-fitted score) against whether it is right
    order = np.lexsort((-z, groups))
    first = order[np.r_[True, groups[order][1:] != groups[order][:-1]]]
    wq = _group_weights(groups[first], unknown_share)
    cal: dict = {"calibration": calibration}
    if 0 < y[first].sum() < len(first):
        if calibration == "platt":
            top = LogisticRegression(C=1e4, max_iter=2000, random_state=0).fit(z[first, None], y[first],
                                                                             sample_weight=wq)
            cal["platt"] = (float(top.coef_[0, 0]), float(top.intercept_[0]))
        else:
            from sklearn.isotonic import IsotonicRegression

            iso = IsotonicRegression(y_min=0.0, y_max=1.0, out_of_bounds="clip").fit(z[first], y[first],
                                                                                     sample_weight=wq)
            cal["isotonic"] = (tuple(iso.X_thresholds_.tolist()), tuple(iso.y_thresholds_.tolist()))
    calibrated = dataclasses.replace(stage1, **cal)
    p_top = calibrated.calibrated(z[first])
    # relevant: the known-pass queries whose object the other scenes hold (groups 2q with a right row)
    has_right = np.unique(groups[y & (groups % 2 == 0)])
    relevant = float(wq[np.isin(groups[first], has_right)].sum())
    accept = _weighted_best_accept(p_top, y[first], wq, relevant)
    what = {"boosted": f"GradientBoostingClassifier ({', '.join(f'{k} {v}' for k, v in BOOSTING.items())})",
            "logistic": "LogisticRegression"}[model]
    how = (f"cross-fitted over {min(CROSS_FOLDS, len(np.unique(scenes)))} scene groups" if cross_fit
           else "on its own training rows")
    note = (f"{len(y)} leave-one-scene-out rows ({int(y.sum())} right names) from {n_views} views; "
            f"scikit-learn {sklearn.__version__} {what} + {calibration} calibration of the top candidate "
            f"{how}; unknown share {unknown_share:g}")
    return dataclasses.replace(calibrated, accept=accept, unknown_share=unknown_share, trained_on=note)
