"""The ``fused`` recogniser (issue 12) beside the single-descriptor pipelines.

1. ``mosd/dev``, database from all of ``mosd/learn``, end to end (kinrec's segmentation) and with
   the ground-truth masks: identity F1 / P / R, the error breakdown, known-vs-unknown AUC.
2. ``mosd/learn`` leave one scene out (kinrec's segmentation and ground-truth masks): identity F1,
   expected calibration error of ``fused``'s confidence, median ms per scene.
3. Multi-frame voting on the vfh_views folders' own-object views (``cluster_0``, see BENCHMARKS.md):
   single-frame accuracy against the 9-frame mean-log-probability vote.

Nothing here is tuned on dev: the combiner is learned from the training database
(leave-one-scene-out inside it), so is the accept probability (``Combiner.accept``), and the
channel set is whatever the database holds.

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

DEV_METHODS = ("fused", "vfh", "fpfh-hue", "hough", "color-hist", "orb")
VOTE_WINDOW = 9
TRIED = (
    'Also tried, on those views at unknown share 0.1 (learn F1 0.840, ECE 0.081, dev AUC 0.792 as kept): '
    "each candidate's rank per channel as extra features (learn F1 0.821); the gap to the second "
    "candidate's logit as a second Platt input (learn F1 0.836, ECE 0.104, dev AUC 0.768); scikit-learn's"
    ' `HistGradientBoostingClassifier` (random_state 0) instead of the logistic regression: its top name '
    "is right more often (98 against 96 of 112 learn views, 40 against 38 of dev's 53 known) but Platt-"
    'scaled on its own training rows it is over-confident (learn F1 0.742, P 1.0, R 0.59; dev F1 0.29): '
    'it would need cross-fitted logits for its calibration, not done.'
)
"""Other variants measured with the same harness (session notes, not re-run here)."""
SHARES = (0.02, 0.05, 0.1, 0.15, 0.3, 0.5)
"""The unknown shares (the combiner's prior, ``combiner.UNKNOWN_SHARE``) compared on learn."""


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


def prior_choice(models) -> dict[float, dict[str, float]]:
    """``UNKNOWN_SHARE`` chosen on learn: leave one scene out over the database's own views (their
    ground-truth masks), the combiner re-learned from the other scenes for every share (one set of
    training rows per fold), each held-out view named by the fold's combiner at its own accept
    probability. Identity F1 and the expected calibration error of the top probability."""
    from kinrec.evaluate.calibration import reliability
    from kinrec.recognize.combiner import EvidenceModel, fit_rows, training_evidence

    src = np.asarray(models.sources, str)
    got: dict[float, list[tuple[bool, bool, float]]] = {s: [] for s in SHARES}  # (named, right, p)
    for scene in np.unique(src):
        fold = models.subset(src != scene)
        ev = EvidenceModel(fold)
        x, y, groups = training_evidence(fold, ev)
        held = np.flatnonzero(src == scene)
        evidence = [ev.evidence({k: models.descriptors[k][q] for k in ev.matrices}, models.sizes[q]) for q in held]
        for share in SHARES:
            comb = fit_rows(x, y, groups, ev, share, len(fold.names))
            for q, e in zip(held, evidence):
                p = comb.name_probabilities(e.features)[0] if comb is not None and len(e.names) else np.zeros(0)
                top = int(np.argmax(p)) if len(p) else -1
                right = top >= 0 and e.names[top] == models.names[q]
                conf = float(p[top]) if top >= 0 else 0.0
                got[share].append((conf >= comb.accept if comb is not None else False, bool(right), conf))
    out = {}
    for share, rows in got.items():
        named, right, conf = (np.array(v) for v in zip(*rows))
        tp, fp = int((named & right).sum()), int((named & ~right).sum())
        prec, rec = tp / max(tp + fp, 1), tp / len(rows)
        out[share] = {"f1": 2 * prec * rec / max(prec + rec, 1e-12), "precision": prec, "recall": rec,
                      "ece": reliability(conf, right)["ece"], "top_right": float(right.mean())}
    return out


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
        prior = prior_choice(models)
        print("prior", prior)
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
        import shutil

        plot_dir = Path(__file__).resolve().parent / "results" / "fused_plots"
        plot_dir.mkdir(parents=True, exist_ok=True)
        for src, dst in ((out / "learn_fused_seg" / "reliability.png", "reliability_learn_loso.png"),
                         (out / "dev_fused_seg" / "reliability.png", "reliability_dev.png")):
            if src.exists():
                shutil.copy(src, plot_dir / dst)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    coef = dict(zip(fused_note.get("features", []), np.round(fused_note.get("coef", []), 2).tolist()))
    lines += [
        f"Database: all of `mosd/learn` ({len(models)} views of {len(np.unique(models.names))} objects, "
        f"described in {t_train:.0f} s). The combiner (logistic regression, `kinrec/recognize/combiner.py`) "
        f"is learned from that database alone: {fused_note.get('trained_on', '–')}. Channels used: "
        f"{', '.join(fused_note.get('channels', []))}. Nothing was chosen on dev: the features, the "
        "regularisation (scikit-learn's default), the prior share of unknown objects the probabilities "
        f"assume ({fused_note.get('unknown_share', float('nan')):g}, chosen on learn: table below) and the "
        "accept probability (`min_confidence` unset: the database's own F1-maximising probability over its "
        f"leave-one-scene-out queries, {fused_note.get('accept', float('nan')):.2f} for all of learn) were "
        "fixed before dev was run.", "",
        "### The prior share of unknowns, chosen on mosd/learn (leave one scene out over the database's "
        "views, ground-truth masks; the combiner re-learned per fold)", "",
        "| unknown share | identity F1 | P | R | top name right | ECE |", "|---|---|---|---|---|---|",
        *[f"| {sh:g} | {_f(r['f1'])} | {_f(r['precision'])} | {_f(r['recall'])} | {_f(r['top_right'])} | "
          f"{_f(r['ece'])} |" for sh, r in prior.items()], "",
        "Chosen: the highest F1 (0.1; `combiner.UNKNOWN_SHARE`). Version 1 of the combiner weighed the "
        "known and the unknown pass of every view alike (0.5) and divided each candidate's probability by "
        "the sum over candidates; version 2 weighs the passes to the chosen share and keeps the top "
        "candidate's Platt probability (the others share the rest).", "",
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
        "Combiner coefficients (standardised features): "
        + ", ".join(f"{k} {v}" for k, v in coef.items()) + ".", "",
        "Tried and not kept (measured in the session that made version 2, on the same learn views "
        "and dev's ground-truth-mask views, unknown share 0.5): a second, geometric stage that aligns "
        "the stage-1 top three names (CRH roll + ICP, the `vfh` pipeline's alignment) and weighs the "
        "symmetric inlier fit, its margin and both inlier fractions with the stage-1 logit. Learn F1 "
        "0.788 against 0.806 without it, dev F1 0.519 both, dev AUC 0.800 against 0.821, at ten times "
        "the training time (760 s CPU against 81 s for the leave-one-scene-out run). " + TRIED, "",
        f"This section: one run of `bench/bench_fused.py`, {wall / 60:.1f} min wall, {cpu / 60:.1f} min CPU "
        "of the main process (the evaluations run in 2 worker processes).",
    ]
    path = write_section("fused", "\n".join(lines))
    print(path.read_text())


if __name__ == "__main__":
    main()
