"""The 2.5D Hough-spectrum and 2D image recognisers (issue 9) on real mOSD scenes.

Protocol 1: ``mosd/learn``, leave one scene out, given the ground-truth masks (no segmentation
errors): every annotated object of the held-out scene is named by its best-scoring view among the
objects of the other 44 scenes, for

- hough: w = alpha w_CS + (1 - alpha) w_HS over alpha in {0, 0.25, 0.5, 0.75, 1} (plot);
- color-hist: the H-S histogram under each of OpenCV's four comparisons;
- sift, orb: the RANSAC homography's inlier count after Lowe's ratio test;
- vfh and fpfh-hue beside them (``kinrec evaluate --gt-masks``: their unknown thresholds apply, so
  a rejection counts as a miss).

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
from _common import DATA, RESULTS, median_p90, need_shared, write_section  # noqa: E402

from kinrec.features._color import hs_histogram  # noqa: E402
from kinrec.features._color_hist import HIGHER_IS_BETTER, compare_hist_many  # noqa: E402
from kinrec.features._color_spectrum import color_fitness, color_spectrum  # noqa: E402
from kinrec.features._hough import (  # noqa: E402
    DEFAULT_POINTS,
    DEFAULT_RHO_BINS,
    DEFAULT_STEP,
    ZERO_MEAN,
    fused_fitness,
    hough_spectrum,
    mask_contour,
    sample_contour,
    spectrum_fitness,
)
from kinrec.features._keypoints import detect_keypoints, homography_inliers, ratio_matches  # noqa: E402
from kinrec.io.groundtruth import gt_objects, load_groundtruth  # noqa: E402
from kinrec.io.pcd import read_pcd  # noqa: E402
from kinrec.recognize.image_object import image_object  # noqa: E402
from kinrec.recognize.keypoints import object_keypoints  # noqa: E402

ALPHAS = (0.0, 0.25, 0.5, 0.75, 1.0)
COMPARES = ("correlation", "chisqr", "intersection", "bhattacharyya")
VISIBILITIES = ("full", "partial", "heavy")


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
            out.append(Sample(stem, obj.name, obj.visibility, img.mask, mask_contour(img.mask),
                              img.colors, img.gray, kps))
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
    n = len(samples)
    out = np.zeros((n, n))
    for i, q in enumerate(samples):
        qxy, qd = q.keypoints[kind]
        for j, v in enumerate(samples):
            if v.scene == q.scene:
                continue
            vxy, vd = v.keypoints[kind]
            out[i, j] = homography_inliers(qxy, vxy, ratio_matches(qd, vd, kind))
    return out


def _row(label: str, acc: dict[str, float]) -> str:
    return (f"| {label} | {acc['full']:.3f} | {acc['partial']:.3f} | {acc['heavy']:.3f} | "
            f"{acc['all']:.3f} |")


def _time(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    return median_p90(times)


def speed(samples: list[Sample]) -> dict[str, tuple[float, float]]:
    """Per-object time (ms) of each method against a 100-view database: from the object's mask and
    pixels (grey image converted once per frame, not counted) to the best view."""
    db, queries = samples[:100], samples[100:] or samples[:10]
    hs_db = np.stack([hough_spectrum(sample_contour(s.contour)) for s in db])
    cs_db = np.stack([color_spectrum(s.colors) for s in db])
    hh_db = np.stack([hs_histogram(s.colors).ravel() for s in db]).astype(np.float64)
    out: dict[str, list[float]] = {"hough": [], "color-hist": [], "orb": []}
    for q in queries:
        def hough(q=q):
            hs = hough_spectrum(sample_contour(mask_contour(q.mask)))
            w_hs, rot = spectrum_fitness(hs, hs_db)
            w = fused_fitness(color_fitness(color_spectrum(q.colors), cs_db), w_hs, 0.5)
            return int(np.argmax(w)), rot

        def color_hist(q=q):
            return int(np.argmax(compare_hist_many(hs_histogram(q.colors), hh_db, "correlation")))

        def orb(q=q):
            xy, d = detect_keypoints(q.gray, q.mask, "orb")
            return int(np.argmax([homography_inliers(xy, v.keypoints["orb"][0],
                                                     ratio_matches(d, v.keypoints["orb"][1], "orb"))
                                  for v in db]))

        for key, fn, rep in (("hough", hough, 5), ("color-hist", color_hist, 5), ("orb", orb, 1)):
            out[key].append(_time(fn, rep)[0])
    return {k: median_p90(v) for k, v in out.items()}


def evaluate_protocol1(methods: tuple[str, ...]) -> dict[str, dict]:
    """``kinrec evaluate mosd/learn --split leave-one-scene-out --gt-masks --method M`` reports."""
    from kinrec.evaluate.report import write_report
    from kinrec.evaluate.runner import EvalOptions, evaluate_dataset
    from kinrec.evaluate.splits import parse_split

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for method in methods:
            options = EvalOptions(method=method, split=parse_split("leave-one-scene-out"), gt_masks=True,
                                  n_jobs=2)
            out[method] = write_report(evaluate_dataset(DATA / "mosd" / "learn", options=options),
                                       Path(tmp) / method)
    return out


def evaluate_protocol2(methods: tuple[str, ...]) -> tuple[dict[str, dict], int]:
    """``kinrec evaluate mosd/dev --db <all of learn> --method M`` (kinrec's segmentation) reports,
    and the database's view count."""
    from kinrec.evaluate.report import write_report
    from kinrec.evaluate.runner import EvalOptions, evaluate_dataset
    from kinrec.recognize.training import build_models, describe_jobs, jobs_from_groundtruth

    jobs = jobs_from_groundtruth(DATA / "mosd" / "groundtruth_learn.json", DATA / "mosd" / "learn")
    models = build_models(describe_jobs(jobs, n_jobs=2).records)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for method in methods:
            options = EvalOptions(method=method, groundtruth=DATA / "mosd" / "groundtruth_dev.json", n_jobs=2)
            out[method] = write_report(evaluate_dataset(DATA / "mosd" / "dev", models=models, options=options),
                                       Path(tmp) / method)
    return out, len(models)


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


def main() -> None:
    need_shared()
    t0 = time.perf_counter()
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
    t_kp = time.perf_counter()
    by_kind = {k: loso_accuracy(samples, keypoint_scores(samples, k)) for k in ("sift", "orb")}
    t_kp = time.perf_counter() - t_kp
    p1 = evaluate_protocol1(("vfh", "fpfh-hue", "hough", "color-hist"))
    p2, n_learn_views = evaluate_protocol2(("vfh", "fpfh-hue", "hough", "color-hist", "sift", "orb"))
    plot = alpha_plot(by_alpha, RESULTS / "hough2d_alpha.png")
    best_compare = max(COMPARES, key=lambda m: by_compare[m]["all"])

    lines += ["| method | full | partial | heavy | all |", "|---|---|---|---|---|"]
    for a in ALPHAS:
        lines.append(_row(f"hough alpha={a:g}", by_alpha[a]))
    for m in COMPARES:
        lines.append(_row(f"color-hist --compare {m}" + (" (best: default)" if m == best_compare else ""),
                          by_compare[m]))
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
    load = os.getloadavg()[0]
    sp = speed(samples)
    targets = {"hough": 10.0, "color-hist": 2.0, "orb": 20.0}
    lines += ["", "Speed per object against a 100-view database (from mask and pixels to the best view; ms; "
              f"load average {load:.1f} on {os.cpu_count()} cores when it began):", "",
              "| method | median | p90 | target |", "|---|---|---|---|"]
    lines += [f"| {k} | {sp[k][0]:.2f} | {sp[k][1]:.2f} | <= {targets[k]:g} |" for k in targets]
    lines += ["", f"Loading the 45 scenes with SIFT and ORB keypoints: {t_load:.1f} s; keypoint LOSO matching "
              f"(both kinds, all pairs): {t_kp:.1f} s."]
    text = "\n".join(lines)
    print(text)
    write_section("hough2d", text)


if __name__ == "__main__":
    main()
