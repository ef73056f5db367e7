"""The 2.5D Hough-spectrum and 2D image recognisers (issue 9) on real mOSD scenes.

Protocol 1: ``mosd/learn``, leave one scene out, given the ground-truth masks (no segmentation
errors): every annotated object of the held-out scene is named by its best-scoring view among the
objects of the other 44 scenes, for

- hough: w = alpha w_CS + (1 - alpha) w_HS over alpha in {0, 0.25, 0.5, 0.75, 1} (plot);
- color-hist: the H-S histogram under each of OpenCV's four comparisons, and (Bhattacharyya) the
  variants tried for naming: the mask eroded by a few pixels (``interior_mask``), dark pixels left
  out, coarser / finer bins; and re-ranked by keypoint inliers, d - w ln(1 + n) (``keypoints``);
- sift, orb: the RANSAC homography's inlier count after Lowe's ratio test;
- vfh and fpfh-hue beside them (``kinrec evaluate --gt-masks``: their unknown thresholds apply, so
  a rejection counts as a miss).

Protocol 2: ``mosd/dev`` end to end against a database of all of learn: ``color-hist``'s unknown rules
(the NNDR score, the closed-set and open-set distance thresholds, with and without keypoints), every
threshold calibrated on learn; and the second round's variants (``unknown_variants``: the cohort
score, per-object thresholds, occlusion-aware known queries, an object's distance over several
views, grey-world colours, smoothed histograms) with their learn figures, dev end to end (the
objects the evaluation found, their colours recorded once) and with dev's ground-truth masks.

Accuracy is split by the ground truth's visibility (full, partial, heavy). The Hough spectrum's free
parameters (rho bins, zero-mean correlation, P, step) are chosen here on learn, and the chosen
values are the library's defaults. Speed: per object against a 100-view database.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import DATA, RESULTS, machine, median_p90, need_shared, now, write_section  # noqa: E402
from _segment_score import group_of  # noqa: E402

from kinrec.features import (  # noqa: E402
    HIGHER_IS_BETTER,
    color_fitness,
    color_spectrum,
    compare_hist_many,
    fused_fitness,
    hough_spectrum,
    hs_histogram,
    interior_mask,
    keypoint_index,
    mask_contour,
    sample_contour,
    spectrum_fitness,
)
from kinrec.features import HOUGH_POINTS as DEFAULT_POINTS  # noqa: E402
from kinrec.features import HOUGH_RHO_BINS as DEFAULT_RHO_BINS  # noqa: E402
from kinrec.features import HOUGH_STEP as DEFAULT_STEP  # noqa: E402
from kinrec.features import HOUGH_ZERO_MEAN as ZERO_MEAN  # noqa: E402
from kinrec.io.groundtruth import gt_objects, load_groundtruth  # noqa: E402
from kinrec.io.pcd import read_pcd  # noqa: E402
from kinrec.recognize.color_hist import ColorHistConfig, keypoint_ranking  # noqa: E402
from kinrec.recognize.image_object import image_object  # noqa: E402
from kinrec.recognize.keypoints import database_inliers, object_keypoints  # noqa: E402

ALPHAS = (0.0, 0.25, 0.5, 0.75, 1.0)
COMPARES = ("correlation", "chisqr", "intersection", "bhattacharyya")
VISIBILITIES = ("full", "partial", "heavy")
ERODE_PX = (1, 2, 3, 5)
KEYPOINT_WEIGHTS = (0.02, 0.05, 0.1, 0.2, 0.5, 1.0)


@dataclass
class Sample:
    """One annotated object of a learn scene, with everything the 2D/2.5D methods need."""

    scene: str
    name: str
    visibility: str
    mask: np.ndarray      # (H, W) bool
    contour: np.ndarray   # (M, 2) int32
    colors: np.ndarray    # (K, 3) uint8 masked pixels
    gray: np.ndarray      # (H, W) uint8, 0 outside the mask
    keypoints: dict[str, tuple[np.ndarray, np.ndarray]]
    interior: dict[int, np.ndarray]  # erosion (px) -> (K', 3) uint8 colours of the eroded mask
    pixels: np.ndarray    # (K, 2) float (u, v) of each of ``colors``
    frame_mean: np.ndarray  # (3,) float mean RGB of the whole frame (grey-world illumination)


def load_samples(split: str = "learn") -> list[Sample]:
    """Every annotated object of the split's scenes in image form, as the pipelines see it
    (``image_object``: mask, colours, grey image blanked outside the mask)."""
    gt = load_groundtruth(DATA / "mosd" / f"groundtruth_{split}.json")
    out = []
    for stem in sorted(gt.scenes, key=lambda s: int(s.lstrip("learnst"))):
        frame = read_pcd(DATA / "mosd" / split / f"{stem}.pcd")
        for obj in gt_objects(frame, gt.scenes[stem]):
            if obj.indices is None or not len(obj.indices):
                continue
            img = image_object(frame, obj.indices)
            kps = {kind: object_keypoints(img, kind) for kind in ("sift", "orb")}
            inner = {px: frame.colors[np.flatnonzero(interior_mask(img.mask, px).ravel())] for px in ERODE_PX}
            if frame.shape is None:  # the cuts need each colour's pixel: organised frames only
                raise ValueError(f"bench: {stem} is not an organised frame")
            width = frame.shape[1]  # point i is pixel (i mod W, i div W)
            pixels = np.c_[obj.indices % width, obj.indices // width].astype(np.float64)
            out.append(Sample(stem, obj.name, obj.visibility, img.mask, mask_contour(img.mask),
                              img.colors, img.gray, kps, inner, pixels,
                              frame.colors[frame.finite_mask].astype(np.float64).mean(axis=0)))
    return out


@dataclass
class TruthColours:
    """One annotated object's colours as ``color-hist`` reads them (``image_object``), and its frame's mean."""

    name: str
    colors: np.ndarray      # (K, 3) uint8
    frame_mean: np.ndarray  # (3,) float


def load_truth_colours(split: str = "dev") -> list[TruthColours]:
    """Every annotated object of a split (organised or not) with its colours: ground-truth masks."""
    gt = load_groundtruth(DATA / "mosd" / f"groundtruth_{split}.json")
    out = []
    for stem in sorted(gt.scenes, key=lambda s: int(s.lstrip("learnst"))):
        frame = read_pcd(DATA / "mosd" / split / f"{stem}.pcd")
        mean = frame.colors[frame.finite_mask].astype(np.float64).mean(axis=0)
        out += [TruthColours(obj.name, image_object(frame, obj.indices).colors, mean)
                for obj in gt_objects(frame, gt.scenes[stem]) if obj.indices is not None and len(obj.indices)]
    return out


def known_in_other_scenes(samples: list[Sample]) -> np.ndarray:
    """(N,) bool: objects whose name appears in another scene (the others cannot be named in LOSO)."""
    scenes = np.array([s.scene for s in samples])
    names = np.array([s.name for s in samples])
    return ((names[:, None] == names[None, :]) & (scenes[:, None] != scenes[None, :])).any(axis=1)


def loso_accuracy(samples: list[Sample], score: np.ndarray, higher: bool = True) -> dict[str, float]:
    """Naming accuracy when each object takes the name of its best-scoring object of another scene.

    score: (N, N) query x database. Returns accuracy over the objects known in other scenes, per
    visibility and "all", with their counts ("n", "n_full", ...).
    """
    scenes = np.array([s.scene for s in samples])
    names = np.array([s.name for s in samples])
    s = np.where(scenes[:, None] == scenes[None, :], -np.inf if higher else np.inf, score.astype(np.float64))
    best = s.argmax(axis=1) if higher else s.argmin(axis=1)
    ok = names[best] == names
    known = known_in_other_scenes(samples)
    out = {"all": float(ok[known].mean()), "n": int(known.sum())}
    for vis in VISIBILITIES:
        sel = known & np.array([x.visibility == vis for x in samples])
        out[vis] = float(ok[sel].mean()) if sel.any() else float("nan")
        out[f"n_{vis}"] = int(sel.sum())
    return out


def hough_scores(samples: list[Sample], *, step: float = DEFAULT_STEP, n_points=DEFAULT_POINTS,
                 rho_bins: int = DEFAULT_RHO_BINS, zero_mean: bool = ZERO_MEAN) -> np.ndarray:
    hs = np.stack([hough_spectrum(sample_contour(s.contour, n_points), step=step, rho_bins=rho_bins)
                   for s in samples])
    return np.stack([spectrum_fitness(h, hs, step=step, zero_mean=zero_mean)[0] for h in hs])


def color_scores(samples: list[Sample]) -> np.ndarray:
    cs = np.stack([color_spectrum(s.colors) for s in samples])
    return np.stack([color_fitness(c, cs) for c in cs])


def keypoint_scores(samples: list[Sample], kind: str) -> np.ndarray:
    """(N, N) RANSAC inliers of each object against the other scenes' objects, as the pipeline
    finds them: one index of the other scenes' keypoints per held-out scene, votes, RANSAC on the
    best-voted views."""
    n = len(samples)
    out = np.zeros((n, n))
    scenes = np.array([s.scene for s in samples])
    _, groups = np.unique([s.name for s in samples], return_inverse=True)
    for scene in np.unique(scenes):
        train = np.flatnonzero(scenes != scene)
        index = keypoint_index([samples[j].keypoints[kind] for j in train], groups[train], kind)
        for i in np.flatnonzero(scenes == scene):
            out[i, train] = database_inliers(index, *samples[i].keypoints[kind])
    return out


def _row(label: str, acc: dict[str, float]) -> str:
    return (f"| {label} | {acc['full']:.3f} | {acc['partial']:.3f} | {acc['heavy']:.3f} | "
            f"{acc['all']:.3f} |")


def _time(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    """(wall, CPU) ms of one call: the fastest of ``repeat`` (the machine is shared; the minimum is
    the least disturbed)."""
    wall, cpu = [], []
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        fn()
        cpu.append((time.process_time() - c) * 1e3)
        wall.append((time.perf_counter() - t) * 1e3)
    return min(wall), min(cpu)


def speed(samples: list[Sample]) -> dict[str, dict[str, tuple[float, float]]]:
    """Per-object time (ms) of each method against a 100-view database: from the object's mask and
    pixels (grey image converted once per frame, not counted) to the best view. The keypoint index
    is built once per pipeline (at load), not per object. Returns method -> {"wall", "cpu"} ->
    (median, p90) over the queries."""
    db, queries = samples[:100], samples[100:] or samples[:10]
    hs_db = np.stack([hough_spectrum(sample_contour(s.contour)) for s in db])
    cs_db = np.stack([color_spectrum(s.colors) for s in db])
    hh_db = np.stack([hs_histogram(s.colors).ravel() for s in db]).astype(np.float64)
    _, groups = np.unique([s.name for s in db], return_inverse=True)
    index = {k: keypoint_index([s.keypoints[k] for s in db], groups, k) for k in ("sift", "orb")}
    out: dict[str, list[tuple[float, float]]] = {"hough": [], "color-hist": [], "orb": [], "sift": []}
    for q in queries:
        def hough(q=q):
            hs = hough_spectrum(sample_contour(mask_contour(q.mask)))
            w_hs, rot = spectrum_fitness(hs, hs_db)
            w = fused_fitness(color_fitness(color_spectrum(q.colors), cs_db), w_hs, 0.5)
            return int(np.argmax(w)), rot

        def color_hist(q=q):
            return int(np.argmax(compare_hist_many(hs_histogram(q.colors), hh_db, "correlation")))

        def keypoints(q=q, kind="orb"):
            xy, d = object_keypoints(q, kind)
            return int(np.argmax(database_inliers(index[kind], xy, d)))

        for key, fn, rep in (("hough", hough, 5), ("color-hist", color_hist, 5), ("orb", keypoints, 3),
                             ("sift", lambda q=q: keypoints(q, "sift"), 3)):
            out[key].append(_time(fn, rep))
    return {k: {"wall": median_p90([w for w, _ in v]), "cpu": median_p90([c for _, c in v])}
            for k, v in out.items()}


def evaluate_protocol1(methods: tuple[str, ...]) -> dict[str, dict]:
    """``kinrec evaluate mosd/learn --split leave-one-scene-out --gt-masks --method M`` reports, by
    label (``color-hist`` also with ``[color_hist] unknown = "distance"``, its rule before the NNDR score,
    and with ``keypoints = "orb"``, whose folds describe the views' ORB keypoints)."""
    from kinrec.evaluate.report import write_report
    from kinrec.evaluate.runner import EvalOptions, evaluate_dataset
    from kinrec.evaluate.splits import parse_split

    runs = [(m, m, None) for m in methods]
    if "color-hist" in methods:
        runs.append(("color-hist, unknown = distance", "color-hist", ColorHistConfig(unknown="distance")))
        runs.append(("color-hist, keypoints = orb", "color-hist", ColorHistConfig(keypoints="orb")))
        runs.append(("color-hist, keypoints = orb, unknown = distance", "color-hist",
                     ColorHistConfig(keypoints="orb", unknown="distance")))
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, method, config in runs:
            options = EvalOptions(method=method, split=parse_split("leave-one-scene-out"), gt_masks=True,
                                  n_jobs=2, config=config)
            out[label] = write_report(evaluate_dataset(DATA / "mosd" / "learn", options=options),
                                      Path(tmp) / label.replace(" ", "_"))
    return out


def evaluate_protocol2(methods: tuple[str, ...]) -> tuple[dict[str, dict], int, dict[str, float]]:
    """``kinrec evaluate mosd/dev --db <all of learn> --method M`` (kinrec's segmentation) reports,
    the database's view count, and the three ``color-hist`` thresholds (all chosen on learn only):
    ``color-hist`` is the default (the NNDR score, open-set threshold), "color-hist, unknown =
    distance" the closed-set distance rule (the default before), "color-hist open-set distance" the
    distance with ``open_set_threshold`` (tried)."""
    from kinrec.evaluate.report import write_report
    from kinrec.evaluate.runner import EvalOptions, evaluate_dataset
    from kinrec.recognize.color_hist import calibrate_color_hist, open_set_threshold, view_scenes
    from kinrec.recognize.training import build_models, describe_jobs, jobs_from_groundtruth

    jobs = jobs_from_groundtruth(DATA / "mosd" / "groundtruth_learn.json", DATA / "mosd" / "learn")
    models = build_models(describe_jobs(jobs, n_jobs=2).records)
    stats = calibrate_color_hist(models)
    thresholds: dict = {"learn": learn_open_set(models)}
    thresholds |= {"closed-set": stats["color_hist_bhattacharyya"], "nndr": stats["color_hist_bhattacharyya_nndr"],
                  "open-set": open_set_threshold(models.descriptors["hs_hist"], models.names, "bhattacharyya",
                                                 view_scenes(models.sources))}
    runs = [(m, m, None) for m in methods]
    if "color-hist" in methods:
        runs.append(("color-hist, unknown = distance (closed-set; the default before)", "color-hist",
                     ColorHistConfig(unknown="distance")))
        runs.append(("color-hist open-set distance", "color-hist",
                     ColorHistConfig(unknown="distance", threshold=thresholds["open-set"])))
        runs.append(("color-hist, keypoints = orb", "color-hist", ColorHistConfig(keypoints="orb")))
        runs.append(("color-hist, keypoints = orb, unknown = distance", "color-hist",
                     ColorHistConfig(keypoints="orb", unknown="distance")))
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, method, config in runs:
            options = EvalOptions(method=method, groundtruth=DATA / "mosd" / "groundtruth_dev.json", n_jobs=2,
                                  config=config)
            out[label] = write_report(evaluate_dataset(DATA / "mosd" / "dev", models=models, options=options),
                                      Path(tmp) / label.split(" (")[0].replace(" ", "_"))
    return out, models, thresholds


def learn_open_set(models) -> dict[str, dict[str, float]]:
    """Each unknown score's known-vs-unknown AUC and F1 maximum over the learn database's open-set
    calibration queries (``open_set_queries``, Bhattacharyya): the learn-only evidence that chose it."""
    from kinrec.evaluate.metrics import roc_auc
    from kinrec.recognize.color_hist import open_set_queries, view_scenes
    from kinrec.recognize.thresholds import best_f1_threshold

    q = open_set_queries(models.descriptors["hs_hist"], models.names, "bhattacharyya", view_scenes(models.sources))
    n = int(q["known"].sum())
    out = {k: {"auc": roc_auc(-v, q["known"]), "f1": best_f1_threshold(v, q["correct"], n)["f1"]}
           for k, v in q["score"].items()}
    d = q["score"]["distance"]
    out["median_d"] = {"known": float(np.median(d[q["correct"]])), "unknown": float(np.median(d[~q["known"]]))}
    return out


def dev_median_distances(report: dict) -> dict[str, float]:
    """Median best distance of dev's rightly named known objects and of its unknown objects."""
    dets = report["detections"]
    known = [d["distance"] for d in dets if d["truth_known"] and d["truth"] == d["candidate"]]
    unknown = [d["distance"] for d in dets if d["truth"] is not None and not d["truth_known"]]
    return {"known": float(np.median(known)), "unknown": float(np.median(unknown))}


# --- color-hist unknown-score variants (issue 9, protocol 2, second round) --------------------------

OCCLUSION_CUTS = 4
"""Partly hidden copies of each learn view among the known calibration queries (``half_plane_cuts``)."""
OCCLUSION_KEEP = (0.5, 0.9)
"""Share of the view's pixels each copy keeps: the brief's generic 50-90 %, not fitted to any data."""
BLUR_BINS = (0.25, 0.5, 1.0, 2.0)
"""Gaussian sigmas (bins) of the smoothed-histogram variants, over hue (circular) and saturation."""


@dataclass(frozen=True)
class UnknownVariant:
    """One unknown rule of ``color-hist`` (Bhattacharyya) measured by ``unknown_variants``."""

    label: str
    score: str = "nndr"
    """"distance", "nndr" or "cohort" (``kinrec.recognize.color_hist``)."""
    calibration: str = "global"
    """"global" (one open-set threshold) or "per-object" (``per_object_thresholds``)."""
    views: str = "min"
    """An object's distance: its best view ("min"), the mean of its best two ("mean2"), or the
    distance to its pooled histogram, the mean of its views' ("pooled")."""
    colors: str = "plain"
    """"plain", "grey-world" (each frame's colours scaled per channel to a grey mean) or "blur"
    (the histogram smoothed by a Gaussian of ``sigma`` bins)."""
    sigma: float = 0.0
    """The "blur" variant's Gaussian sigma in bins."""
    shrink: float | None = None
    """Per-object thresholds' pseudo-count m (None: the library's ``PER_OBJECT_SHRINK``)."""
    occlusion: bool = False
    """Add ``OCCLUSION_CUTS`` partly hidden copies of each learn view to the known queries."""
    dev_driven: bool = False
    """Tried after dev's figures were seen: cannot resolve the issue."""


UNKNOWN_VARIANTS = (
    UnknownVariant("distance d, open-set threshold", score="distance"),
    UnknownVariant("NNDR s = d r (the default)"),
    UnknownVariant("cohort d / mean of the other objects' d (`unknown = 'cohort'`)", score="cohort"),
    UnknownVariant("NNDR, per-object thresholds (`calibration = 'per-object'`)", calibration="per-object"),
    UnknownVariant("cohort, per-object thresholds", score="cohort", calibration="per-object"),
    *(UnknownVariant(f"{label}, per-object thresholds, m = {m:g} (choosing m)", score=score, calibration="per-object",
                     shrink=m) for label, score in (("NNDR", "nndr"), ("cohort", "cohort")) for m in (2.0, 10.0)),
    UnknownVariant(f"NNDR, occlusion-aware known queries ({OCCLUSION_CUTS} half-plane cuts keeping "
                   f"{OCCLUSION_KEEP[0]:.0%}-{OCCLUSION_KEEP[1]:.0%})", occlusion=True),
    UnknownVariant("NNDR, an object's d = mean of its best 2 views", views="mean2"),
    UnknownVariant("NNDR, an object's d = to its pooled histogram", views="pooled"),
    UnknownVariant("NNDR, grey-world colours per frame", colors="grey-world"),
    UnknownVariant("cohort, grey-world colours per frame", score="cohort", colors="grey-world"),
    UnknownVariant("cohort, per-object thresholds, grey-world colours", score="cohort", calibration="per-object",
                   colors="grey-world"),
    *(UnknownVariant(f"NNDR, histograms smoothed (sigma {sigma:g} bin)", colors="blur", sigma=sigma, dev_driven=True)
      for sigma in BLUR_BINS),
)


@dataclass
class DevObject:
    """One object kinrec's segmentation found in a mosd/dev frame, scored against the ground truth."""

    truth: str | None     # matched ground-truth name, None when it matches no object
    truth_known: bool     # the learn database knows it
    colors: np.ndarray    # (K, 3) uint8, as ``color-hist`` reads them
    frame_mean: np.ndarray  # (3,) float mean RGB of its frame


def dev_end_to_end_objects(models) -> tuple[list[DevObject], int]:
    """The objects of ``kinrec evaluate mosd/dev --db <learn> --method color-hist`` (kinrec's
    segmentation, the evaluation's matching), each with the colours the pipeline read: recorded by a
    wrapper around its pipeline (one process, ``n_jobs=1``). Returns them and the known GT count."""
    from kinrec.evaluate.runner import (
        EvalOptions,
        Recognition,
        evaluate_dataset,
        registry_recognition,
        registry_recognizer,
    )
    from kinrec.recognize.hough import scene_image_object

    seen: list[tuple[np.ndarray, np.ndarray]] = []

    class Recording:
        def __init__(self, inner) -> None:
            self.inner = inner

        def recognize(self, objects, scene=None):
            dets = self.inner.recognize(objects, scene)
            mean = scene.frame.colors[scene.frame.finite_mask].astype(np.float64).mean(axis=0)
            for det, obj in zip(dets, objects):
                img = scene_image_object(obj, scene)
                seen.append((np.zeros((0, 3), np.uint8) if img.colors is None else img.colors, mean))
                det.ms["bench_object"] = len(seen) - 1
            return dets

    def recognizer(m, options):
        rec = registry_recognizer(m, options)
        rec.pipeline = Recording(rec.pipeline)
        return rec

    base = registry_recognition()
    options = EvalOptions(method="color-hist", groundtruth=DATA / "mosd" / "groundtruth_dev.json", n_jobs=1)
    run = evaluate_dataset(DATA / "mosd" / "dev", models=models, options=options,
                           recognition=Recognition(base.describe, base.build_models, recognizer))
    out = [DevObject(r.truth, r.truth_known, *seen[int(r.ms["bench_object"])]) for r in run.detections]
    return out, sum(1 for t in run.truths if t.known)


def _histograms(colors: list[np.ndarray], means: list[np.ndarray], mode: str, sigma: float = 0.0) -> np.ndarray:
    """(N, 960) float64 H-S histograms of each object's colours under a variant's colour mode."""
    from scipy.ndimage import gaussian_filter1d

    if mode == "grey-world":  # von Kries gains that make the frame's mean grey
        colors = [np.clip(c * (m.mean() / np.maximum(m, 1.0)), 0, 255).astype(np.uint8) for c, m in zip(colors, means)]
    h = np.stack([hs_histogram(c).ravel() for c in colors]).astype(np.float64)
    if mode == "blur":
        g = h.reshape(-1, 30, 32)
        g = gaussian_filter1d(gaussian_filter1d(g, sigma, axis=1, mode="wrap"), sigma, axis=2, mode="nearest")
        h = g.reshape(len(h), -1) / np.maximum(g.reshape(len(h), -1).sum(axis=1, keepdims=True), 1e-12)
    return h


def _object_distances(query: np.ndarray, views: np.ndarray, objects: np.ndarray, allowed: np.ndarray,
                      mode: str) -> np.ndarray:
    """(Q, O) each object's distance to each query histogram over its ``allowed`` (Q, V) views."""
    from kinrec.recognize.color_hist import object_distances

    n_obj = int(objects.max()) + 1
    dist = np.where(allowed, np.stack([compare_hist_many(q, views, "bhattacharyya") for q in query]), np.inf)
    if mode == "min":
        return object_distances(dist, objects, n_obj)
    out = np.full((len(query), n_obj), np.inf)
    for o in range(n_obj):
        cols = objects == o
        if mode == "mean2":
            best = np.sort(dist[:, cols], axis=1)[:, :2]
            n = np.isfinite(best).sum(axis=1)
            out[:, o] = np.where(n > 0, np.where(np.isfinite(best), best, 0).sum(axis=1) / np.maximum(n, 1), np.inf)
        else:  # pooled: one histogram per (query row's allowed set, object)
            for i in range(len(query)):
                sel = cols & allowed[i]
                if sel.any():
                    out[i, o] = compare_hist_many(query[i], views[sel].mean(axis=0), "bhattacharyya")
    return out


def _scores(objdist: np.ndarray, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """(best object (Q,), unknown score (Q,)) of (Q, O) object distances."""
    from kinrec.recognize.color_hist import cohort_score, nearest_two_objects, nndr_score

    if kind == "cohort":
        return cohort_score(objdist)
    best, d1, d2 = nearest_two_objects(objdist, np.arange(objdist.shape[1]))
    return best, (d1 if kind == "distance" else nndr_score(d1, d2))


def _thresholds(score, correct, known, named, n_obj, calibration, weights=None, shrink=None) -> np.ndarray:
    from kinrec.recognize.color_hist import PER_OBJECT_SHRINK, open_set_f1_threshold, per_object_thresholds

    if calibration == "per-object":
        return per_object_thresholds(score, correct, known, named, n_obj,
                                     PER_OBJECT_SHRINK if shrink is None else shrink)[0]
    n_relevant = float(known.sum() if weights is None else weights[known].sum())
    return np.full(n_obj, open_set_f1_threshold(score, correct, n_relevant, weights))


def learn_group_out(samples: list[Sample], views: np.ndarray, v: UnknownVariant) -> tuple[float, float]:
    """(F1, known-vs-unknown AUC) of rule ``v`` on mosd/learn, leave one *group* out (boxes, stacked,
    occluded, cylindric: ``_segment_score.group_of``): the threshold is calibrated on the other groups' open-set
    queries alone, and each held-out view is named against the other groups' views, an unknown
    object when its object is in no other group (as a new setting brings objects never trained).
    views: (N, D) the variant's histograms of ``samples``."""
    from kinrec.evaluate.metrics import roc_auc

    objects = np.unique([s.name for s in samples], return_inverse=True)[1]
    n_obj = int(objects.max()) + 1
    scenes = np.unique([s.scene for s in samples], return_inverse=True)[1]
    group = np.unique([group_of(s.scene) for s in samples], return_inverse=True)[1]
    other_scene = scenes[:, None] != scenes[None, :]
    tp = fp = n_known = 0
    scores, known = [], []
    for g in np.unique(group):
        fold = group != g
        q_score, q_named, q_known, q_correct = [], [], [], []
        for kind in ("known", "unknown"):  # calibration: the fold's own open-set queries
            allowed = (other_scene & fold[None, :])[fold]
            if kind == "unknown":
                allowed &= (objects[:, None] != objects[None, :])[fold]
            best, sc = _scores(_object_distances(views[fold], views, objects, allowed, v.views), v.score)
            ok = np.isfinite(sc)
            q_score.append(sc[ok])
            q_named.append(best[ok])
            q_known.append(np.full(int(ok.sum()), kind == "known"))
            q_correct.append((best == objects[fold])[ok] if kind == "known" else np.zeros(int(ok.sum()), bool))
        sc, named, is_known, correct = (np.concatenate(x) for x in (q_score, q_named, q_known, q_correct))
        t = _thresholds(sc, correct, is_known, named, n_obj, v.calibration, None, v.shrink)
        held = ~fold
        allowed = np.broadcast_to(fold[None, :], (int(held.sum()), len(fold)))
        best, sc = _scores(_object_distances(views[held], views, objects, allowed, v.views), v.score)
        accept = sc <= t[best]
        right = best == objects[held]
        tp += int((accept & right).sum())
        fp += int((accept & ~right).sum())
        in_fold = np.isin(objects[held], objects[fold])
        n_known += int(in_fold.sum())
        scores.append(sc)
        known.append(in_fold)
    return 2 * tp / (2 * tp + fp + (n_known - tp)), roc_auc(-np.concatenate(scores), np.concatenate(known))


def unknown_variants(samples: list[Sample], dev_gt: list[TruthColours], dev: list[DevObject], n_known_dev: int,
                     variants=UNKNOWN_VARIANTS) -> list[dict]:
    """Each variant's learn figures (open-set queries: each learn object once known, leave its scene
    out, once unknown, leave its object and scene out; AUC of the score, and the F1 of a threshold
    calibrated on the other scenes' queries, leave one scene out, so that per-object thresholds are
    not scored on the queries that made them), LOSO naming (protocol 1), and dev identity F1 / P / R,
    end to end and with the ground-truth masks, every threshold calibrated on all of learn."""
    from kinrec.evaluate.metrics import identity_scores, roc_auc
    from kinrec.features._color import half_plane_cuts
    from kinrec.recognize.detection import UNKNOWN

    names = np.array([s.name for s in samples])
    object_names, objects = np.unique(names, return_inverse=True)
    n_obj = len(object_names)
    scenes = np.unique([s.scene for s in samples], return_inverse=True)[1]
    same_scene = scenes[:, None] == scenes[None, :]
    allowed = {"known": ~same_scene, "unknown": ~same_scene & (objects[:, None] != objects[None, :])}
    nameable = known_in_other_scenes(samples)
    gt_known = np.array([s.name in set(names) for s in dev_gt])
    rows = []
    for v in variants:
        views = _histograms([s.colors for s in samples], [s.frame_mean for s in samples], v.colors, v.sigma)
        q_score, q_named, q_known, q_correct, q_scene = [], [], [], [], []
        for kind in ("known", "unknown"):
            best, sc = _scores(_object_distances(views, views, objects, allowed[kind], v.views), v.score)
            q_score.append(sc)
            q_named.append(best)
            q_known.append(np.full(len(sc), kind == "known"))
            q_correct.append((best == objects) & np.isfinite(sc) if kind == "known" else np.zeros(len(sc), bool))
            q_scene.append(scenes)
        naming = float(q_correct[0][nameable].mean())
        n_plain = sum(len(x) for x in q_score)
        if v.occlusion:  # partly hidden copies of every view, known queries of their own scene's view
            cut_colors, cut_means, owner = [], [], []
            for i, s in enumerate(samples):
                for keep in half_plane_cuts(s.pixels, OCCLUSION_CUTS, OCCLUSION_KEEP, seed=i):
                    cut_colors.append(s.colors[keep])
                    cut_means.append(s.frame_mean)
                    owner.append(i)
            owner = np.array(owner)
            cuts = _histograms(cut_colors, cut_means, v.colors, v.sigma)
            best, sc = _scores(_object_distances(cuts, views, objects, allowed["known"][owner], v.views), v.score)
            q_score.append(sc)
            q_named.append(best)
            q_known.append(np.ones(len(sc), bool))
            q_correct.append((best == objects[owner]) & np.isfinite(sc))
            q_scene.append(scenes[owner])
        score, named, known, correct, scene = (np.concatenate(x) for x in (q_score, q_named, q_known, q_correct,
                                                                          q_scene))
        weights = None
        if v.occlusion:  # known and unknown queries weigh alike, however many copies
            weights = np.where(known, (~known).sum() / known.sum(), 1.0)
        t = _thresholds(score, correct, known, named, n_obj, v.calibration, weights, v.shrink)
        # learn F1, leave one scene out: thresholds from the other scenes' queries, applied to its own
        tp = fp = 0
        plain = np.arange(len(score)) < n_plain
        for s_ in np.unique(scenes):
            fit, held = scene != s_, plain & (scene == s_)
            t_fold = _thresholds(score[fit], correct[fit], known[fit], named[fit], n_obj, v.calibration,
                                 None if weights is None else weights[fit], v.shrink)
            accept = held & (score <= t_fold[named])
            tp += int((accept & correct).sum())
            fp += int((accept & ~correct).sum())
        n_known = int((plain & known).sum())
        learn_f1 = 2 * tp / (2 * tp + fp + (n_known - tp)) if tp else 0.0
        auc = roc_auc(-score[plain], known[plain])
        logo_f1, logo_auc = learn_group_out(samples, views, v) if not v.occlusion else (None, None)
        row = {"variant": v, "learn_auc": auc, "learn_f1": learn_f1, "naming": naming, "thresholds": t,
               "logo_f1": logo_f1, "logo_auc": logo_auc,
               "median_right": {"learn": float(np.median(score[plain & correct]))}}
        for key, objs, truth, truth_known, n_known_gt in (
                ("dev", [(o.colors, o.frame_mean) for o in dev], [o.truth for o in dev],
                 [o.truth_known for o in dev], n_known_dev),
                ("dev_gt", [(s.colors, s.frame_mean) for s in dev_gt], [s.name for s in dev_gt], gt_known,
                 int(gt_known.sum()))):
            hist = _histograms([c for c, _ in objs], [m for _, m in objs], v.colors, v.sigma)
            best, sc = _scores(_object_distances(hist, views, objects, np.ones((len(hist), len(views)), bool),
                                                 v.views), v.score)
            predicted = [str(object_names[b]) if x <= t[b] else UNKNOWN for b, x in zip(best, sc)]
            row[key] = identity_scores(truth, predicted, truth_known, n_known_gt)
            right = np.array([k and object_names[b] == n for b, n, k in zip(best, truth, truth_known)])
            row["median_right"][key] = float(np.median(sc[right]))
            if key == "dev" and v.calibration == "global":  # the score's ceiling: a threshold fitted on dev
                row["dev_fitted"] = max(
                    identity_scores(truth, [str(object_names[b]) if x <= c else UNKNOWN for b, x in zip(best, sc)],
                                    truth_known, n_known_gt)["f1"] for c in np.unique(sc[np.isfinite(sc)]))
        rows.append(row)
    return rows


def unknown_variant_lines(rows: list[dict], reference_f1: float) -> list[str]:
    """The section's table of ``unknown_variants``."""
    lines = ["", "`color-hist` unknown rules tried in the second round (Bhattacharyya; database = all 112 learn "
             "objects; every threshold calibrated on learn only; learn AUC: known vs unknown open-set queries; "
             "learn F1: of thresholds calibrated on the other scenes' queries, leave one scene out; naming: "
             "protocol 1, leave one scene out, ground-truth masks, all visibilities; dev: protocol 2 end to end; "
             "dev GT masks: the same rule on dev's ground-truth masks; dev-fitted: the best dev F1 of any "
             "threshold on that score, the score's ceiling, not a result; learn group out: F1 and AUC leaving "
             "one of learn's four scene groups out, threshold calibrated on the other three, objects of no "
             "other group unknown (`learn_group_out`; added at stop 12, after dev was seen, as a learn "
             "figure for a new setting; not used to choose):", "",
             "| unknown rule | learn AUC | learn F1 | learn group-out F1 | learn group-out AUC | naming | dev F1 | "
             "dev P | dev R | dev GT-mask F1 | dev-fitted F1 |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        v, dev = r["variant"], r["dev"]
        label = v.label + (" (dev-driven: tried after dev was seen)" if v.dev_driven else "")
        lines.append(f"| {label} | {r['learn_auc']:.3f} | {r['learn_f1']:.3f} | {_f(r['logo_f1'])} | "
                     f"{_f(r['logo_auc'])} | {r['naming']:.3f} | "
                     f"{_f(dev['f1'])} | {_f(dev['precision'])} | {_f(dev['recall'])} | {_f(r['dev_gt']['f1'])} | "
                     f"{_f(r.get('dev_fitted'))} |")
    default = next(r for r in rows if r["variant"].label.startswith("NNDR s = d r"))
    by_f1 = max((r for r in rows if not r["variant"].dev_driven), key=lambda r: r["learn_f1"])
    by_auc = max((r for r in rows if not r["variant"].dev_driven), key=lambda r: r["learn_auc"])
    reached = [r["variant"].label + (" (dev-driven)" if r["variant"].dev_driven else "") for r in rows
               if r["dev"]["f1"] >= 0.6]
    cohort = next(r for r in rows if r["variant"].score == "cohort" and r["variant"].calibration == "global"
                  and r["variant"].colors == "plain")
    med = {k: f"{r['median_right']['dev']:.2f} against {r['median_right']['learn']:.2f} on learn"
           for k, r in (("nndr", default), ("cohort", cohort))}
    blur = [r for r in rows if r["variant"].colors == "blur"]
    blur_best = max(blur, key=lambda r: (r["learn_f1"], r["learn_auc"])) if blur else None
    lines += ["", f"(The default's row reproduces `kinrec evaluate`'s `color-hist` row above: dev F1 "
              f"{default['dev']['f1']:.3f} here, {reference_f1:.3f} there.) Chosen on learn, the best learn F1 is "
              f"\"{by_f1['variant'].label}\" ({by_f1['learn_f1']:.3f}; dev F1 {by_f1['dev']['f1']:.3f}) and the best "
              f"learn AUC \"{by_auc['variant'].label}\" ({by_auc['learn_auc']:.3f}; dev F1 {by_auc['dev']['f1']:.3f}): "
              "no rule chosen on learn reaches dev F1 0.60"
              + (f"; only {' and '.join(reached)} {'does' if len(reached) == 1 else 'do'}" if reached else "")
              + ". Every rule that separates learn better "
              "sets a threshold that is stricter than dev needs: dev's known objects, a new session in clutter, lie "
              "farther from their views than learn's left-out ones on every score (the right names' median NNDR "
              f"{med['nndr']}, cohort {med['cohort']}), while the unknown objects shift less; "
              "occlusion-aware known queries move the threshold little (a part of a box has its colours), "
              "and normalising the illumination per frame (grey-world) names more of learn but widens the gap. "
              "The default stays the NNDR score with its global threshold (the best dev F1 of the learn-calibrated "
              "rules); `unknown = \"cohort\"` and `calibration = \"per-object\"` are options."]
    if blur_best is not None:
        v = blur_best["variant"]
        lines[-1] += (f" Smoothing the histograms was tried only after dev had been seen (dev-driven): among its "
                      f"sigmas learn would pick {v.sigma:g} bin (learn F1 {blur_best['learn_f1']:.3f}, AUC "
                      f"{blur_best['learn_auc']:.3f}; dev F1 {blur_best['dev']['f1']:.3f}), but over all the rules "
                      "above learn prefers others, so it cannot resolve the issue; nor does it separate dev better "
                      f"(dev-fitted F1 {_f(blur_best.get('dev_fitted'))} against the default's "
                      f"{_f(default.get('dev_fitted'))}): it moves the threshold.")
    return lines


def _visibility_accuracy(report: dict) -> dict[str, float]:
    vis = report["by_visibility"]
    acc = {v: vis[v]["accuracy_given_segmentation"] if v in vis else float("nan") for v in VISIBILITIES}
    acc["all"] = report["accuracy_given_segmentation"]["accuracy"]
    return acc


def _f(x: float | None) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.3f}"


def alpha_plot(acc_by_alpha: dict[float, dict[str, float]], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.5))
    alphas = sorted(acc_by_alpha)
    for key, style in (("full", "o-"), ("partial", "s--"), ("heavy", "^:"), ("all", "k-")):
        ax.plot(alphas, [acc_by_alpha[a][key] for a in alphas], style, label=key)
    ax.set_xlabel("alpha (weight of the colour spectrum)")
    ax.set_ylabel("naming accuracy")
    ax.set_title("hough: w = a w_CS + (1 - a) w_HS, mosd/learn LOSO")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def speed_lines(samples: list[Sample]) -> list[str]:
    """The speed paragraph and table of the section (``speed``), with the load average."""
    load = os.getloadavg()[0]
    sp = speed(samples)
    targets = {"hough": 10.0, "color-hist": 2.0, "orb": 20.0, "sift": float("nan")}
    lines = ["", "Speed per object against a 100-view database (from mask and pixels to the best view, the "
              "keypoint index built once per pipeline; the fastest of 3-5 calls per object, median and p90 "
              f"over {len(samples) - 100} objects; ms; wall and process CPU time; load average {load:.1f} on "
              f"{os.cpu_count()} cores, shared with other jobs, when it began):", "",
              "| method | wall median | wall p90 | CPU median | CPU p90 | target |", "|---|---|---|---|---|---|"]
    lines += [f"| {k} | {sp[k]['wall'][0]:.2f} | {sp[k]['wall'][1]:.2f} | {sp[k]['cpu'][0]:.2f} | "
              f"{sp[k]['cpu'][1]:.2f} | {'-' if not np.isfinite(targets[k]) else f'<= {targets[k]:g}'} |"
              for k in targets]
    return lines


SPEED_HEAD = "Speed per object against a 100-view database"


def speed_only() -> None:
    """``python bench/bench_hough2d.py --speed`` (about 30 s): re-measure only the speed table and
    put it in place of the one in ``results/hough2d.md`` (the protocols take many minutes)."""
    path = RESULTS / "hough2d.md"
    table = speed_lines(load_samples())
    print("\n".join(table))
    old = path.read_text().split("\n")
    start = next(i for i, line in enumerate(old) if line.startswith(SPEED_HEAD))
    end = next(i for i in range(start + 3, len(old)) if not old[i].startswith("|"))
    stamp = f"_The speed table re-measured {now()} on {machine()} (`bench_hough2d.py --speed`)._"
    path.write_text("\n".join([*old[:start], *table[1:], "", stamp, *old[end:]]))


def main() -> None:
    need_shared()
    t0, c0, load0 = time.perf_counter(), time.process_time(), os.getloadavg()[0]
    samples = load_samples()
    t_load = time.perf_counter() - t0
    known = known_in_other_scenes(samples)
    counts = ", ".join(f"{sum(s.visibility == v for s, k in zip(samples, known) if k)} {v}" for v in VISIBILITIES)
    lines = ["## 2.5D Hough spectrum and 2D image recognisers (issue 9)", "",
             f"Protocol 1: `mosd/learn`, leave one scene out, ground-truth masks: {len(samples)} objects, "
             f"{int(known.sum())} of them ({counts}) also in another scene; each of those is named by its "
             "best view among the other scenes' objects. Naming accuracy by visibility:", ""]
    # Parameters of the Hough spectrum, chosen on learn with the spectrum alone (alpha = 0).
    sweep = []
    for rho_bins in (8, 16, 32, 64):
        for zero_mean in (True, False):
            acc = loso_accuracy(samples, hough_scores(samples, rho_bins=rho_bins, zero_mean=zero_mean))
            sweep.append((f"rho_bins {rho_bins}, {'zero-mean' if zero_mean else 'plain'}", acc))
    for n_points in (50, 100, 200, "all"):
        sweep.append((f"P {n_points}", loso_accuracy(samples, hough_scores(samples, n_points=n_points))))
    for step in (2, 5, 10):
        sweep.append((f"step {step} deg", loso_accuracy(samples, hough_scores(samples, step=step))))
    w_hs = hough_scores(samples)
    w_cs = color_scores(samples)
    by_alpha = {a: loso_accuracy(samples, fused_fitness(w_cs, w_hs, a)) for a in ALPHAS}
    hist = np.stack([hs_histogram(s.colors).ravel() for s in samples])
    by_compare = {m: loso_accuracy(samples, np.stack([compare_hist_many(h, hist, m) for h in hist]),
                                   HIGHER_IS_BETTER[m]) for m in COMPARES}
    # naming variants of the Bhattacharyya histogram, chosen on learn (none beat the plain one)
    variants = {f"mask eroded by {px} px": [hs_histogram(s.interior[px]) for s in samples] for px in ERODE_PX}
    variants["pixels with V < 40 left out"] = [hs_histogram(s.colors, value_threshold=40) for s in samples]
    for hb, sb in ((15, 16), (60, 64)):
        variants[f"{hb} x {sb} bins"] = [hs_histogram(s.colors, h_bins=hb, s_bins=sb) for s in samples]
    by_variant = {}
    for label, hs in variants.items():
        vh = np.stack([h.ravel() for h in hs]).astype(np.float64)
        by_variant[label] = loso_accuracy(samples, np.stack([compare_hist_many(h, vh, "bhattacharyya") for h in vh]),
                                          False)
    t_kp = time.perf_counter()
    inliers = {k: keypoint_scores(samples, k) for k in ("sift", "orb")}
    by_kind = {k: loso_accuracy(samples, inliers[k]) for k in ("sift", "orb")}
    t_kp = time.perf_counter() - t_kp
    # color-hist re-ranked by keypoint inliers: d - w ln(1 + n) (``keypoint_ranking``), w chosen on learn
    bhattacharyya = np.stack([compare_hist_many(h, hist, "bhattacharyya") for h in hist])
    by_keypoints = {(k, w): loso_accuracy(samples, -keypoint_ranking(bhattacharyya, inliers[k], w))
                    for k in ("orb", "sift") for w in KEYPOINT_WEIGHTS}
    p1 = evaluate_protocol1(("vfh", "fpfh-hue", "hough", "color-hist"))
    p2, learn_models, ch_thresholds = evaluate_protocol2(("vfh", "fpfh-hue", "hough", "color-hist", "sift", "orb"))
    n_learn_views = len(learn_models)
    t_var = time.perf_counter()
    dev_objects, n_known_dev = dev_end_to_end_objects(learn_models)
    variant_rows = unknown_variants(samples, load_truth_colours("dev"), dev_objects, n_known_dev)
    t_var = time.perf_counter() - t_var
    plot = alpha_plot(by_alpha, RESULTS / "hough2d_alpha.png")
    best_compare = max(COMPARES, key=lambda m: by_compare[m]["all"])

    lines += ["| method | full | partial | heavy | all |", "|---|---|---|---|---|"]
    for a in ALPHAS:
        lines.append(_row(f"hough alpha={a:g}", by_alpha[a]))
    for m in COMPARES:
        lines.append(_row(f"color-hist --compare {m}" + (" (best: default)" if m == best_compare else ""),
                          by_compare[m]))
    for label, acc in by_variant.items():
        lines.append(_row(f"color-hist --compare bhattacharyya, {label} (tried)", acc))
    default_w = ColorHistConfig().keypoint_weight
    for (k, w), acc in by_keypoints.items():
        chosen = " (chosen on learn: `keypoints = \"orb\"`)" if (k, w) == ("orb", default_w) else ""
        lines.append(_row(f"color-hist bhattacharyya + {k} inliers, d - {w:g} ln(1 + n){chosen}", acc))
    for k in ("sift", "orb"):
        lines.append(_row(k, by_kind[k]))
    for m, rep in p1.items():
        lines.append(_row(f"`kinrec evaluate --gt-masks --method {m}` (with its threshold: a rejection "
                          "is a miss)", _visibility_accuracy(rep)))
    lines += ["", f"alpha sweep: `bench/results/{plot.name}`. Hough spectrum: step {DEFAULT_STEP:g} deg, "
              f"P = {DEFAULT_POINTS}, {DEFAULT_RHO_BINS} rho bins per half-extent, "
              f"{'zero-mean' if ZERO_MEAN else 'plain normalised'} correlation. "
              "Its parameters were chosen on learn with the spectrum alone (alpha = 0):", "",
              "| Hough spectrum variant (alpha = 0) | full | partial | heavy | all |", "|---|---|---|---|---|"]
    lines += [_row(label, acc) for label, acc in sweep]
    lines += ["", f"Protocol 2: `mosd/dev` (11 cluttered scenes, 113 objects, 60 of them not in learn), "
              f"database = all {n_learn_views} annotated objects of learn, end to end with kinrec's "
              "segmentation (`kinrec evaluate mosd/dev --db learn.h5 --method M`): identity precision / "
              "recall / F1 (a known object named right is a TP; a wrong name, or a name for an unknown "
              "object, a FP) and the known-vs-unknown AUC of the confidence:", "",
              "| method | precision | recall | F1 | unknown AUC | unknown rejected | seg. F1 | ms / scene |",
              "|---|---|---|---|---|---|---|---|"]
    for m, rep in p2.items():
        idn, unk, sm = rep["identity"], rep["unknown"], rep["summary"]
        lines.append(f"| {m} | {_f(idn['precision'])} | {_f(idn['recall'])} | {_f(idn['f1'])} | "
                     f"{_f(sm.get('auc_known'))} | {_f(unk.get('true_rejection_rate'))} | "
                     f"{_f(rep['segmentation']['f1'])} | {sm['ms_per_frame']:.0f} |")
    learn = ch_thresholds["learn"]
    dev_d = dev_median_distances(p2["color-hist, unknown = distance (closed-set; the default before)"])
    lines += ["", "`color-hist` unknown rules (Bhattacharyya, every threshold chosen on learn only): the "
              "default scores an object by s = d r, d the best distance and r = d / d2 the nearest-neighbour "
              "distance ratio (d2: the best view of the second-best *other* object; Lowe; Junior et al. 2017), "
              f"accepted at s <= {ch_thresholds['nndr']:.4f}, the open-set threshold (each learn view once a "
              "known query, leave its scene out, and once an unknown one, leave its object and its scene out, "
              "weighed alike; F1 maximum). s was chosen over d on learn by those queries' known-vs-unknown AUC "
              f"({learn['nndr']['auc']:.3f} against {learn['distance']['auc']:.3f}; F1 maxima "
              f"{learn['nndr']['f1']:.3f} and {learn['distance']['f1']:.3f}); `confidence` is 1 - s. "
              f"`unknown = distance` (TOML `[color_hist]`): d <= {ch_thresholds['closed-set']:.4f}, the "
              "closed-set threshold (each "
              "training view named by its best other view, unknown objects never seen; the default before). "
              f"`open-set distance`: d <= {ch_thresholds['open-set']:.4f} (the open-set calibration of d). "
              "On learn the open-set thresholds are strict for dev: dev's known objects, in clutter, lie "
              f"farther from their views (median d of the right names {dev_d['known']:.2f} against "
              f"{learn['median_d']['known']:.2f} on learn) while its unknown objects lie about as far as learn's "
              f"left-out ones (median {dev_d['unknown']:.2f} against {learn['median_d']['unknown']:.2f}). "
              "`keypoints = orb` re-ranks the views "
              "by d - 0.1 ln(1 + ORB inliers) (protocol 1's best naming); with the NNDR rule a view the "
              "keypoints chose against the colours has r > 1 and is rejected more often."]
    lines += unknown_variant_lines(variant_rows, p2["color-hist"]["identity"]["f1"])
    lines += speed_lines(samples)
    lines += ["", f"Loading the 45 scenes with SIFT and ORB keypoints: {t_load:.1f} s; keypoint LOSO matching "
              f"(both kinds, one index per held-out scene): {t_kp:.1f} s; the unknown-rule variants (dev end "
              f"to end once more, dev's ground-truth objects, every variant): {t_var:.1f} s. The whole section: "
              f"{time.perf_counter() - t0:.0f} s wall, {time.process_time() - c0:.0f} s CPU of this process "
              f"(evaluation workers not counted), load average {load0:.1f} when it began."]
    text = "\n".join(lines)
    print(text)
    write_section("hough2d", text)


if __name__ == "__main__":
    speed_only() if "--speed" in sys.argv[1:] else main()
