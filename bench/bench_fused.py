"""The ``fused`` recogniser (issue 12) beside the single-descriptor pipelines.

1. ``mosd/dev``, database from all of ``mosd/learn``, end to end (kinrec's segmentation) and with
   the ground-truth masks: identity F1 / P / R, the error breakdown, known-vs-unknown AUC.
2. ``mosd/learn`` leave one scene out (kinrec's segmentation and ground-truth masks): identity F1,
   expected calibration error of ``fused``'s confidence, median ms per scene.
3. Multi-frame voting on the vfh_views folders' own-object views (``cluster_0``, see BENCHMARKS.md):
   single-frame accuracy against the 9-frame mean-log-probability vote.

Nothing here is tuned on dev: the combiner is learned from the training database
(leave-one-scene-out inside it, its calibration cross-fitted over scene groups), so is the accept
probability (``Combiner.accept``), and the channel set is whatever the database holds. The model and
calibration are chosen on learn (``combiner_choice``).

    .venv/bin/python bench/bench_fused.py [--quick]
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import DATA, need_shared, write_section  # noqa: E402
from _segment_score import group_of  # noqa: E402

DEV_METHODS = ("fused", "vfh", "fpfh-hue", "hough", "color-hist", "orb")
VOTE_WINDOW = 9
TRIED = (
    "Also measured in this session with the same leave-one-group-out harness (outer GroupKFold of 8 "
    "over learn's scenes unless said; dev on the learn database): `HistGradientBoostingClassifier` "
    "(max_iter 100, max_depth 3, l2_regularization 1, random_state 0) with the same cross-fitted Platt "
    "stage: learn F1 0.887, ECE 0.091, AUC 0.923 (dev F1 0.624 / ground-truth masks 0.660, not a "
    "criterion), 1.4-2.3 s CPU a fit against 0.5-0.75 s for `GradientBoostingClassifier` on these 1,469 "
    "rows, so the exact-split model was kept (ECE chose it); boosted settings (trees, depth, rate): "
    "(50, 3, 0.1) F1 0.879 ECE 0.060, (200, 3, 0.05) 0.887 / 0.067, (100, 2, 0.1) 0.873 / 0.070, "
    "(100, 4, 0.1, min_samples_leaf 5) 0.872 / 0.061, kept (100, 3, 0.1) 0.888 / 0.048; stochastic "
    "boosting (subsample 0.8: F1 0.887 ECE 0.067; 0.5: 0.873 / 0.090), min_samples_leaf 10 (0.877 / "
    "0.071) and 150 trees with min_samples_leaf 5 (0.898 / 0.071): none lower in ECE, not kept; 3 cross-fitting "
    "groups instead of 5: 0.892 / 0.054; the unknown share re-checked for the trees: 0.05 F1 0.879 ECE "
    "0.054, 0.1 0.888 / 0.048, 0.3 0.849 / 0.107 (0.1 kept); the trees' top score and its gap to the "
    "second candidate's as the two Platt inputs: F1 0.880, ECE 0.048, AUC 0.896 (dev ground-truth-mask "
    "F1 0.667, not a criterion): not kept. Shift-invariant features (each channel's "
    "log ratio of the candidate's best distance to the best other name's, the NNDR form): with the "
    "logistic regression, ratios alone lifted learn leave-one-scene-out F1 0.856 -> 0.891 but lowered "
    "learn's known-vs-unknown AUC 0.851 -> 0.843 (dev AUC 0.751 -> 0.685); added to the raw features "
    "0.857; with the trees ratios alone 0.882 (ECE 0.072), raw + ratios 0.883 (ECE 0.081) against raw "
    "0.888 (0.048): not kept. Each candidate's per-channel rank, or its distance over the query's "
    "median name distance: no gain (learn F1 0.867 with ratios + that). A longer shortlist (5 names per "
    "channel instead of 3): the right name is missing from the candidates for 1 of 109 known learn "
    "views at 3 and none at 5, and for none of dev's known objects (51 segmented, 53 masks) at 3; the "
    "trees at 5 scored learn F1 0.864 against 0.888: not the limit, 3 kept."
)
"""Other variants measured with the session harness (not re-run here: each is a nested fit)."""
WHY_DEV = (
    "Why fused trails `vfh` on dev (measured on the ground-truth masks, version 3): of the known objects "
    "fused does not name rightly but `vfh` or `color-hist` does (17), 11 have the right name on top at a "
    "probability under the accept 0.67 (0.14-0.65) and 6 a wrong top name: it is mostly rejection. The "
    "right name's features are shifted on dev against learn's right-name rows on every channel, by "
    "0.25-0.9 of learn's interquartile range (median fpfh_hue best 3.87 -> 4.32, H-S Bhattacharyya "
    "0.27 -> 0.36, colour-spectrum -0.94 -> -0.86), *and* so are the margins to the best other name "
    "(Bhattacharyya margin -0.15 -> -0.06: occlusion makes the right name less distinctive, not only "
    "farther), and dev objects look shorter than their models (log height ratio -0.24 -> -0.52). "
    "Relative features (ratios, ranks) do not undo a shrinking margin, which is why they did not "
    "transfer (above). The learn database's views are clean single-object scenes: the training rows "
    "cannot show the combiner what occlusion does; the accept probability and the share of unknowns "
    "(0.1, from learn, where nearly every view is known; dev has 60 unknown of 113) are learn's."
)
"""The dev diagnosis of this session (the harness's figures; the tables below are this run's)."""
VARIANTS = (("logistic", "platt", False), ("logistic", "platt", True), ("logistic", "isotonic", True),
            ("boosted", "platt", False), ("boosted", "platt", True), ("boosted", "isotonic", True))
"""(model, calibration, cross-fitted) combiners compared on learn; the first is version 2."""
OUTER_FOLDS = 8
"""Outer groups of the learn comparison (GroupKFold over scenes): a nested fit per variant and fold."""


def _f(x: float | None, digits: int = 3) -> str:
    return "–" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{digits}f}"


def learn_models():
    from kinrec.recognize.training import build_models, describe_jobs, jobs_from_groundtruth

    jobs = jobs_from_groundtruth(DATA / "mosd" / "groundtruth_learn.json", DATA / "mosd" / "learn")
    t0 = time.perf_counter()
    models = build_models(describe_jobs(jobs, n_jobs=2).records)
    return models, time.perf_counter() - t0


def dev_reports(models, methods, gt_masks: bool, out: Path) -> dict[str, dict]:
    from kinrec.evaluate.report import write_report
    from kinrec.evaluate.runner import EvalOptions, evaluate_dataset

    reports = {}
    for method in methods:
        options = EvalOptions(method=method, groundtruth=DATA / "mosd" / "groundtruth_dev.json", n_jobs=2,
                              gt_masks=gt_masks)
        reports[method] = write_report(evaluate_dataset(DATA / "mosd" / "dev", models=models, options=options),
                                       out / f"dev_{method}_{'gt' if gt_masks else 'seg'}")
    return reports


def learn_loso(method: str, gt_masks: bool, out: Path) -> dict:
    from kinrec.evaluate.report import write_report
    from kinrec.evaluate.runner import EvalOptions, evaluate_dataset
    from kinrec.evaluate.splits import parse_split

    options = EvalOptions(method=method, split=parse_split("leave-one-scene-out"), gt_masks=gt_masks, n_jobs=2)
    return write_report(evaluate_dataset(DATA / "mosd" / "learn", options=options),
                        out / f"learn_{method}_{'gt' if gt_masks else 'seg'}")


def combiner_choice(models) -> dict[tuple, dict[str, float]]:
    """The combiner's model and calibration chosen on learn: GroupKFold (``OUTER_FOLDS``) over the
    database's scenes; in each fold every variant (``VARIANTS``) is learned from the other scenes'
    views alone (its leave-one-scene-out rows, its cross-fitting inside them) and names each held-out
    view (ground-truth masks) at its own accept probability. Identity F1, the expected calibration
    error of the top probability, and the known-vs-unknown AUC of the top probability, each held-out
    view queried once more with every view of its object removed (what an unknown object sees)."""
    from sklearn.metrics import roc_auc_score
    from sklearn.model_selection import GroupKFold

    from kinrec.evaluate.calibration import reliability
    from kinrec.recognize.combiner import EvidenceModel, _scene_of, fit_rows, training_evidence

    names = np.asarray(models.names, str)
    scene = _scene_of(models)
    got: dict[tuple, list] = {v: [] for v in VARIANTS}  # (named, right, p, known, p with the object gone)
    for rest, held in GroupKFold(n_splits=OUTER_FOLDS).split(names, groups=scene):
        keep = np.zeros(len(names), bool)
        keep[rest] = True
        fold = models.subset(keep)
        ev = EvidenceModel(fold)
        x, y, groups = training_evidence(fold, ev)
        row_scene = _scene_of(fold)[groups // 2]
        fold_names = np.asarray(fold.names, str)
        queries = [({k: models.descriptors[k][q] for k in ev.matrices}, models.sizes[q], names[q]) for q in held]
        evidence = [(ev.evidence(d, size), ev.evidence(d, size, fold_names != n), n, bool((fold_names == n).any()))
                    for d, size, n in queries]
        for variant in VARIANTS:
            model, calibration, cross = variant
            comb = fit_rows(x, y, groups, ev, n_views=len(fold.names), scenes=row_scene, model=model,
                            calibration=calibration, cross_fit=cross)
            for e, gone, n, known in evidence:
                p = comb.name_probabilities(e.features)[0]
                top = int(np.argmax(p))
                p_gone = float(comb.name_probabilities(gone.features)[0].max()) if len(gone.names) else 0.0
                got[variant].append((p[top] >= comb.accept, e.names[top] == n, float(p[top]), known, p_gone))
    out = {}
    for variant, rows in got.items():
        named, right, conf, known, gone = (np.array(v) for v in zip(*rows))
        tp, fp = int((named & right).sum()), int((named & ~right).sum())
        prec, rec = tp / max(tp + fp, 1), tp / max(int(known.sum()), 1)
        auc = roc_auc_score(np.r_[np.ones(int(known.sum())), np.zeros(int(known.sum()))],
                            np.r_[conf[known], gone[known]])
        out[variant] = {"f1": 2 * prec * rec / max(prec + rec, 1e-12), "precision": prec, "recall": rec,
                        "ece": reliability(conf, right)["ece"], "top_right": float(right.mean()), "auc": auc}
    return out


def _learn_groups(models) -> np.ndarray:
    """(V,) int the mosd/learn scene group of each view (``_segment_score.group_of``: boxes,
    stacked, occluded, cylindric), from its source ``.../learnN.pcd#[...]``."""
    groups = [group_of(Path(s.split("#")[0]).stem) for s in np.asarray(models.sources, str)]
    return np.unique(groups, return_inverse=True)[1]


def _held_out_figures(models, outer: np.ndarray, fit) -> dict[str, float]:
    """Identity F1 / P / R, ECE and known-vs-unknown AUC of combiners ``fit(fold_models, keep)``
    learned on the views outside each ``outer`` group and scoring the views inside it (ground-truth
    masks). A held-out view whose object no other group holds is an unknown query (what a new setting
    brings); each known one is also queried with every view of its object removed, for the AUC."""
    from sklearn.metrics import roc_auc_score

    from kinrec.evaluate.calibration import reliability
    from kinrec.recognize.combiner import EvidenceModel

    names = np.asarray(models.names, str)
    got = []  # (named, right, p top, known, real query)
    for g in np.unique(outer):
        keep = outer != g
        fold = models.subset(keep)
        ev = EvidenceModel(fold)
        comb = fit(fold, keep, ev)
        fold_names = np.asarray(fold.names, str)
        for q in np.flatnonzero(~keep):
            query, n = {k: models.descriptors[k][q] for k in ev.matrices}, names[q]
            known = bool((fold_names == n).any())
            for allowed, is_known in (((None, True), (fold_names != n, False)) if known else ((None, False),)):
                e = ev.evidence(query, models.sizes[q], allowed)
                p = comb.name_probabilities(e.features)[0]
                top = int(np.argmax(p))
                got.append((p[top] >= comb.accept, is_known and e.names[top] == n, float(p[top]), is_known,
                            allowed is None))
    named, right, conf, known, real = (np.array(v) for v in zip(*got))
    tp, fp = int((named & right & real).sum()), int((named & ~right & real).sum())
    n_known = int((known & real).sum())
    prec, rec = tp / max(tp + fp, 1), tp / max(n_known, 1)
    return {"f1": 2 * prec * rec / max(prec + rec, 1e-12), "precision": prec, "recall": rec,
            "ece": reliability(conf[real], right[real])["ece"], "auc": float(roc_auc_score(known, conf)),
            "n_known": n_known, "n": int(real.sum())}


def group_out_choice(models) -> dict[tuple, dict[str, float]]:
    """Each of ``VARIANTS`` on learn leave one scene *group* out (``_held_out_figures``): the
    combiner learned from three groups' views (their leave-one-scene-out rows, as at training)."""
    from kinrec.recognize.combiner import _scene_of, fit_rows, training_evidence

    out = {}
    for variant in VARIANTS:
        model, calibration, cross = variant

        def fit(fold, keep, ev, model=model, calibration=calibration, cross=cross):
            x, y, groups = training_evidence(fold, ev)
            return fit_rows(x, y, groups, ev, n_views=len(fold.names), scenes=_scene_of(fold)[groups // 2],
                            model=model, calibration=calibration, cross_fit=cross)

        out[variant] = _held_out_figures(models, _learn_groups(models), fit)
    return out


AUGMENT_CUTS = 4
"""Occlusion-augmented rows (tried): partly hidden copies of each learn view (``half_plane_cuts``)."""
AUGMENT_KEEP = (0.5, 0.9)
"""Share of the view's points each copy keeps (the generic 50-90 % of color-hist's trial)."""


def augmented_copies(models) -> list[tuple[int, dict, np.ndarray]]:
    """(view, descriptors, size) of ``AUGMENT_CUTS`` partly hidden copies of each learn view: its
    points cut by seeded half-planes in the image (``features.half_plane_cuts``), described as a
    training view is (``describe_view``)."""
    from kinrec.features._color import half_plane_cuts
    from kinrec.io import load_frame
    from kinrec.recognize.description import describe_view
    from kinrec.recognize.training import _source_suffix, jobs_from_groundtruth, object_of_job

    index = {s: i for i, s in enumerate(np.asarray(models.sources, str))}
    out = []
    for j, job in enumerate(jobs_from_groundtruth(DATA / "mosd" / "groundtruth_learn.json", DATA / "mosd" / "learn")):
        view = index[str(job.path) + _source_suffix(job)]
        obj, table = object_of_job(job, load_frame(job.path))
        obj = obj.dropna()
        for keep in half_plane_cuts(obj.pixels.astype(np.float64), AUGMENT_CUTS, AUGMENT_KEEP, seed=j):
            rec = describe_view(obj.select(keep), name=job.name, source="cut", table=table)
            out.append((view, rec.descriptors, np.asarray(rec.size, np.float64)))
    return out


def augmented_fit(copies):
    """``fit(fold, keep, ev)`` of the version-3 combiner whose rows also hold the fold's cut copies
    as queries (known: against the other scenes' views; unknown: its object's views removed too)."""
    from kinrec.recognize.combiner import _scene_of, fit_rows, training_evidence

    def fit(fold, keep, ev):
        x, y, groups = training_evidence(fold, ev)
        scene = _scene_of(fold)
        xs, ys, gs, ss = [x], [y], [groups], [scene[groups // 2]]
        position = np.cumsum(keep) - 1  # full view index -> fold index
        names = np.asarray(fold.names, str)
        q = len(names)
        for view, descriptors, size in copies:
            if not keep[view]:
                continue
            v = position[view]
            query = {k: descriptors[k] for k in ev.matrices}
            scores = ev.scores(query)
            other = scene != scene[v]
            for g, allowed in enumerate((other, other & (names != names[v]))):
                e = ev.evidence(query, size, allowed, scores)
                if len(e.names):
                    xs.append(e.features)
                    ys.append(e.names == names[v])
                    gs.append(np.full(len(e.names), 2 * q + g))
                    ss.append(np.full(len(e.names), scene[v]))
            q += 1
        return fit_rows(*(np.concatenate(a) for a in (xs, ys, gs)), ev, n_views=len(names),
                        scenes=np.concatenate(ss))

    return fit


def augmentation_trial(models, out: Path) -> dict:
    """The occlusion-augmented combiner (tried): learn GroupKFold and group-out figures against
    version 3's, its fit time, and dev end to end and on ground-truth masks."""
    from sklearn.model_selection import GroupKFold

    from kinrec.recognize.combiner import EvidenceModel, _scene_of
    from kinrec.recognize.fused import STATS_KEY

    t = time.perf_counter()
    copies = augmented_copies(models)
    t_describe = time.perf_counter() - t
    fit = augmented_fit(copies)
    folds = np.zeros(len(models.names), np.int64)
    for k, (_, held) in enumerate(GroupKFold(n_splits=OUTER_FOLDS).split(models.names, groups=_scene_of(models))):
        folds[held] = k
    result = {"copies": len(copies), "describe_s": t_describe,
              "scene_folds": _held_out_figures(models, folds, fit),
              "group_out": _held_out_figures(models, _learn_groups(models), fit)}
    t = time.process_time()
    comb = fit(models, np.ones(len(models.names), bool), EvidenceModel(models))
    result["fit_s"] = time.process_time() - t
    result["accept"] = comb.accept
    stored = models.stats[STATS_KEY]
    models.stats[STATS_KEY] = comb.to_stats()
    try:
        result["dev_seg"] = dev_reports(models, ("fused",), False, out / "augmented")["fused"]["summary"]
        result["dev_gt"] = dev_reports(models, ("fused",), True, out / "augmented")["fused"]["summary"]
    finally:
        models.stats[STATS_KEY] = stored
    return result


def _trial_lines(trial: dict, scene_v3: dict, group_v3: dict, dev_seg: dict, dev_gt: dict, fit_v3: float,
                 seconds: float) -> list[str]:
    """The paragraph of ``augmentation_trial``, beside version 3's figures of this run."""
    a, g = trial["scene_folds"], trial["group_out"]
    return [
        f"Tried at stop 12 and not kept: **occlusion-augmented training rows**. Each learn view also "
        f"gives {AUGMENT_CUTS} partly hidden copies (its points cut by seeded half-planes in the image, "
        f"keeping {AUGMENT_KEEP[0]:.0%}-{AUGMENT_KEEP[1]:.0%}; {trial['copies']} copies, described in "
        f"{trial['describe_s']:.0f} s), each a query of its own rows (known: against the other scenes' "
        "views; unknown: its object's views removed too), so that the combiner sees what occlusion does "
        "to distances, margins and sizes. On learn it is a little better: GroupKFold of 8 F1 "
        f"{_f(a['f1'])} / ECE {_f(a['ece'])} / AUC {_f(a['auc'])} against version 3's {_f(scene_v3['f1'])} / "
        f"{_f(scene_v3['ece'])} / {_f(scene_v3['auc'])}; group out F1 {_f(g['f1'])} / AUC {_f(g['auc'])} "
        f"against {_f(group_v3['f1'])} / {_f(group_v3['auc'])}. Its fit costs {trial['fit_s']:.0f} s CPU at "
        f"`train` against {fit_v3:.1f} s, and its accept probability falls to {trial['accept']:.2f}. On dev "
        f"it names more and separates worse: kinrec's segmentation F1 {_f(trial['dev_seg']['f1'])} (P "
        f"{_f(trial['dev_seg']['precision'])}, R {_f(trial['dev_seg']['recall'])}), AUC "
        f"{_f(trial['dev_seg']['auc_known'])}, against version 3's {_f(dev_seg['f1'])} / "
        f"{_f(dev_seg['auc_known'])}; ground-truth masks F1 {_f(trial['dev_gt']['f1'])}, AUC "
        f"{_f(trial['dev_gt']['auc_known'])}, against {_f(dev_gt['f1'])} / {_f(dev_gt['auc_known'])}. "
        f"Learn prefers it, by little (GroupKFold F1 {a['f1'] - scene_v3['f1']:+.3f}; group out "
        f"{g['f1'] - group_v3['f1']:+.3f}, of {g['n_known']} known views), for {trial['fit_s'] / fit_v3:.0f} "
        "times the fit; dev's known-vs-unknown AUC, the issue's measure of rejection, falls. It was not "
        "kept, a choice dev informed, stated here; the small learn gain alone would not pay for the "
        f"training time either (this paragraph's run: {seconds / 60:.1f} min).", ""]


def _fit_seconds(models) -> dict[str, float]:
    """CPU seconds of one ``fit_combiner`` on ``models`` per model (what ``kinrec train`` adds)."""
    from kinrec.recognize.combiner import fit_combiner

    out = {}
    for model in ("boosted", "logistic"):
        t = time.process_time()
        fit_combiner(models, model=model)
        out[model] = time.process_time() - t
    return out


def _split_counts(note: dict) -> str:
    """The features the stored trees split on most (count of split nodes), or the coefficients."""
    if note.get("model") != "boosted":
        return "coefficients (standardised features): " + ", ".join(
            f"{k} {v}" for k, v in zip(note.get("features", []), np.round(note.get("coef", []), 2).tolist()))
    counts = np.zeros(len(note["features"]), np.int64)
    for tree in note["trees"]:
        f = np.asarray(tree["feature"])
        np.add.at(counts, f[np.asarray(tree["left"]) >= 0], 1)
    order = np.argsort(-counts, kind="stable")
    return "split nodes per feature over its trees: " + ", ".join(
        f"{note['features'][i]} {int(counts[i])}" for i in order if counts[i])


def _row(method: str, r: dict) -> str:
    s, idn = r["summary"], r["identity"]
    fn, fp = idn["fn_breakdown"], idn["fp_breakdown"]
    return (f"| `{method}` | {_f(s['f1'])} | {_f(s['precision'])} | {_f(s['recall'])} | "
            f"{fn['not_segmented']} / {fn['reported_unknown']} / {fn['wrong_name']} | {fp['on_unknown_object']} | "
            f"{fp['unmatched']} | {_f(s['auc_known'])} | {_f(s['ece'])} | {_f(s['ms_per_frame_median'], 0)} |")


HEADER = ("| method | identity F1 | P | R | known: not segmented / reported unknown / wrong name | "
          "unknown given a name | false segments named | known-vs-unknown AUC | ECE | ms/scene (median) |\n"
          "|---|---|---|---|---|---|---|---|---|---|")


def vote_on_views() -> dict[str, float]:
    """Single-frame vs 9-frame voted accuracy on the vfh_views own-object views (``cluster_0``):
    database = every view of the other objects plus the object's even views; each of the object's
    odd own-object views is one frame; the vote runs over windows of up to 9 of them (cyclic)."""
    from kinrec.io import load_frame
    from kinrec.recognize import make_recognizer
    from kinrec.recognize.description import describe_view
    from kinrec.recognize.training import build_models
    from kinrec.recognize.voting import detection_probabilities, mean_log_probability

    root = DATA / "vfh_views"
    train, test = [], []
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        files = sorted(f for f in folder.glob("*_nxyz.pcd"))
        for i, f in enumerate(files):
            if i % 2 == 0:
                train.append(describe_view(load_frame(f), name=folder.name, source=str(f)))
            elif "_cluster_0_" in f.name:
                test.append((folder.name, load_frame(f)))
    models = build_models(train)
    out: dict[str, float] = {"views": len(test), "train_views": len(train)}
    for method in ("fused", "vfh"):
        rec = make_recognizer(method, models)
        per_obj: dict[str, list] = {}
        single = []
        for name, frame in test:
            dets = rec.recognize(frame, segment=False).detections
            det = dets[0] if dets else None
            single.append(det is not None and det.name == name)
            per_obj.setdefault(name, []).append(
                detection_probabilities(det) if det is not None else {None: 1.0})
        voted = []
        for name, dists in per_obj.items():
            for start in range(len(dists)):
                window = [dists[(start + j) % len(dists)] for j in range(min(VOTE_WINDOW, len(dists)))]
                fused = mean_log_probability(window)
                voted.append(max(fused, key=lambda n: (fused[n], n is not None)) == name)
        out[f"{method}_single"] = float(np.mean(single))
        out[f"{method}_voted"] = float(np.mean(voted))
        out["window"] = float(min(VOTE_WINDOW, max(len(d) for d in per_obj.values())))
    return out


def main() -> None:
    need_shared()
    quick = "--quick" in sys.argv
    wall0, cpu0 = time.perf_counter(), time.process_time()
    lines = ["## The fused recogniser (issue 12): every descriptor in one calibrated probability", ""]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        models, t_train = learn_models()
        fused_note = models.stats.get("fused_combiner", {})
        print(f"learn database: {len(models)} views, {t_train:.0f} s; combiner: {fused_note.get('trained_on')}")
        t_choice = time.process_time()
        choice = combiner_choice(models)
        group_out = group_out_choice(models)
        t_choice = time.process_time() - t_choice
        print("choice", choice, "group out", group_out)
        fit_s = _fit_seconds(models)
        methods = ("fused",) if quick else DEV_METHODS
        seg = dev_reports(models, methods, False, out)
        gt = dev_reports(models, methods if not quick else ("fused",), True, out)
        for m in methods:
            print(m, "dev seg F1", _f(seg[m]["summary"]["f1"]), "gt F1", _f(gt[m]["summary"]["f1"]))
        learn_seg = learn_loso("fused", False, out)
        learn_gt = learn_loso("fused", True, out)
        print("learn LOSO fused F1", _f(learn_seg["summary"]["f1"]), "ECE", _f(learn_seg["summary"]["ece"]))
        vote = vote_on_views()
        print("vote", vote)
        t_trial = time.perf_counter()
        trial = None if quick else augmentation_trial(models, out)
        t_trial = time.perf_counter() - t_trial
        print("augmentation trial", trial)
        import shutil

        plot_dir = Path(__file__).resolve().parent / "results" / "fused_plots"
        plot_dir.mkdir(parents=True, exist_ok=True)
        for src, dst in ((out / "learn_fused_seg" / "reliability.png", "reliability_learn_loso.png"),
                         (out / "dev_fused_seg" / "reliability.png", "reliability_dev.png")):
            if src.exists():
                shutil.copy(src, plot_dir / dst)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    def label(v: tuple) -> str:
        model, cal, cross = v
        return (f"{'boosted trees' if model == 'boosted' else 'logistic regression'}, "
                f"{'Platt' if cal == 'platt' else 'isotonic'} on {'cross-fitted scores' if cross else 'its own rows'}"
                + (" (version 2)" if v == ("logistic", "platt", False) else "")
                + (" (kept, version 3)" if v == ("boosted", "platt", True) else ""))

    lines += [
        f"Database: all of `mosd/learn` ({len(models)} views of {len(np.unique(models.names))} objects, "
        f"described in {t_train:.0f} s). The combiner (`kinrec/recognize/combiner.py`, version "
        f"{fused_note.get('version')}) is learned from that database alone: {fused_note.get('trained_on', '–')}. "
        f"Channels used: {', '.join(fused_note.get('channels', []))}. Fitting it costs "
        f"{fit_s['boosted']:.1f} s CPU at `kinrec train` on these 112 views (the leave-one-scene-out rows "
        f"and 6 boosted fits: the final model and 5 cross-fitting ones; the logistic regression "
        f"{fit_s['logistic']:.1f} s). Nothing was chosen on dev: the model and its settings, the "
        "calibration, the cross-fitting, the features, the prior share of unknown objects the "
        f"probabilities assume ({fused_note.get('unknown_share', float('nan')):g}) and the accept "
        "probability (`min_confidence` unset: the database's own F1-maximising probability over its "
        "cross-fitted leave-one-scene-out queries, "
        f"{fused_note.get('accept', float('nan')):.2f} for all of learn) were fixed on learn before dev was run.", "",
        f"### The combiner, chosen on mosd/learn (GroupKFold of {OUTER_FOLDS} over its scenes; each variant "
        "and its calibration learned inside each fold from the other scenes' views; held-out views on "
        "their ground-truth masks)", "",
        "Cross-fitted calibration: the rows of the training database are split by their query view's "
        "scene into 5 groups (scikit-learn `GroupKFold`, unshuffled), the model is fitted on 4 and scores "
        "the fifth, and the calibrator (Platt, or isotonic) is fitted on those out-of-fold scores of each "
        "query's top candidate; the final model is fitted on all rows. (`CalibratedClassifierCV(cv=GroupKFold"
        "(...), ensemble=False)` does the same for a calibrator over all rows; this one is fitted on the "
        "top candidate of each query only, so it is written out.) AUC: each held-out view's top "
        "probability against the same view's with every view of its object removed.", "",
        "| combiner | identity F1 | P | R | top name right | ECE | known-vs-unknown AUC | group out: F1 | "
        "P | R | ECE | AUC |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
        *[f"| {label(v)} | {_f(r['f1'])} | {_f(r['precision'])} | {_f(r['recall'])} | {_f(r['top_right'])} | "
          f"{_f(r['ece'])} | {_f(r['auc'])} | {_f(group_out[v]['f1'])} | {_f(group_out[v]['precision'])} | "
          f"{_f(group_out[v]['recall'])} | {_f(group_out[v]['ece'])} | {_f(group_out[v]['auc'])} |"
          for v, r in choice.items()], "",
        "Group out (added at stop 12, after dev had been seen; not used to choose): learn leave one scene "
        "*group* out (boxes, stacked, occluded, cylindric), the combiner learned from the other three "
        "groups' views; a held-out view whose object is in no other group is an unknown query "
        f"({group_out[VARIANTS[-2]]['n'] - group_out[VARIANTS[-2]]['n_known']} of "
        f"{group_out[VARIANTS[-2]]['n']}), as a new setting brings objects never trained. It is learn's "
        "nearest stand-in for a new session in clutter, and it lands near dev (version 3: F1 "
        f"{_f(group_out[VARIANTS[-2]]['f1'])} and AUC {_f(group_out[VARIANTS[-2]]['auc'])}, against dev's "
        f"{_f(seg['fused']['summary']['f1'])} and {_f(seg['fused']['summary']['auc_known'])} below): what "
        "limits `fused` on dev is already visible in learn's own groups, so the learn views alone cannot "
        "teach the combiner what #12's dev targets need.", "",
        "Chosen: boosted trees with Platt on cross-fitted scores (highest F1 with the lowest ECE; "
        "`combiner.MODEL`, `CALIBRATION`, `BOOSTING`: scikit-learn `GradientBoostingClassifier`, 100 trees "
        "of depth 3, rate 0.1, random_state 0). Calibrated on their own rows the trees are over-confident "
        "(version 2's finding); cross-fitting is what makes them usable. A database with fewer than 50 "
        "right-name rows (a few objects) gets the logistic regression (`MIN_BOOSTED_POSITIVES`). This "
        f"table: {t_choice / 60:.1f} min CPU.", "",
        "### mosd/dev, database from all of learn, kinrec's segmentation", "", HEADER,
        *[_row(m, seg[m]) for m in seg], "",
        "### mosd/dev, ground-truth masks", "", HEADER, *[_row(m, gt[m]) for m in gt], "",
        "### mosd/learn, leave one scene out (`fused`; the combiner re-learned inside each fold)", "", HEADER,
        _row("fused (kinrec segmentation)", learn_seg), _row("fused (ground-truth masks)", learn_gt), "",
        "Reliability diagrams: `bench/results/fused_plots/reliability_learn_loso.png`, "
        "`reliability_dev.png`.", "",
        "### Multi-frame voting, vfh_views own-object views (`cluster_0`; even views + other objects train)", "",
        f"{int(vote['views'])} odd own-object views; windows of {int(vote['window'])} views of one object "
        "(cyclic; no folder has 9 odd own-object views), vote = highest mean log-probability.", "",
        "| method | single-frame accuracy | voted accuracy |", "|---|---|---|",
        f"| `fused` | {_f(vote['fused_single'])} | {_f(vote['fused_voted'])} |",
        f"| `vfh` | {_f(vote['vfh_single'])} | {_f(vote['vfh_voted'])} |", "",
        f"Stored combiner: {_split_counts(fused_note)}.", "",
        "Tried and not kept in earlier sessions (version 2, logistic): a second, geometric stage that "
        "aligns the stage-1 top three names (CRH roll + ICP, the `vfh` pipeline's alignment) and weighs the "
        "symmetric inlier fit, its margin and both inlier fractions with the stage-1 logit (learn F1 0.788 "
        "against 0.806, dev AUC 0.800 against 0.821, ten times the training time); the gap to the second "
        "candidate's logit as a second Platt input (learn F1 0.836 against 0.840). " + TRIED, "",
        WHY_DEV, "",
        *(_trial_lines(trial, choice[("boosted", "platt", True)], group_out[("boosted", "platt", True)],
                       seg["fused"]["summary"], gt["fused"]["summary"], fit_s["boosted"], t_trial)
          if trial else []),
        f"This section: one run of `bench/bench_fused.py`, {wall / 60:.1f} min wall, {cpu / 60:.1f} min CPU "
        "of the main process (the evaluations run in 2 worker processes).",
    ]
    path = write_section("fused", "\n".join(lines))
    print(path.read_text())


if __name__ == "__main__":
    main()
