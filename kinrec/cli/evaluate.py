"""Score recognition on a dataset against ground truth, with the papers' figures.

A view dataset (a folder per object) is split into train/test views (--split even-odd,
leave-one-out, kfold:K); a scene dataset (a folder of scenes with groundtruth*.json beside it or in
its parent, or --groundtruth FILE) with --split leave-one-scene-out or kfold:K. With --split the
models are built in memory per fold; without it, --db is scored on every frame. Writes report.json,
report.md and PNG plots to --out (default: ./evaluate_<dataset>). Exit 1 when --min-f1 is not met.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import typer

from kinrec.cli.console import console, emit_json, err_console, note, plain_table
from kinrec.cli.input_options import (
    apply_read_options,
    camera_option,
    depth_scale_option,
    intrinsics_option,
    strict_option,
)
from kinrec.cli.options import (
    method_models,
    method_option,
    method_overrides,
    min_confidence_option,
    resolve_method,
)
from kinrec.errors import InputError


def command(
    dataset: Path = typer.Argument(..., help="View dataset (folder per object) or scene folder."),
    db: Path | None = typer.Option(None, "--db", help="Model database to score (not needed with --split)."),
    method: str | None = method_option(),
    split: str | None = typer.Option(
        None, "--split", help="even-odd, leave-one-out, kfold:K (views); leave-one-scene-out, kfold:K "
        "(scenes)."),
    unknown: str | None = typer.Option(None, "--unknown", help="Comma-separated object names held out of "
                                       "training and counted as unknown."),
    gt_masks: bool = typer.Option(False, "--gt-masks", help="Recognise the ground-truth masks instead of "
                                  "kinrec's own segmentation (scenes)."),
    groundtruth: Path | None = typer.Option(None, "--groundtruth", help="Ground-truth JSON of the scenes "
                                            "(docs/groundtruth.md)."),
    out: Path | None = typer.Option(None, "--out", help="Report folder (default ./evaluate_<dataset>)."),
    json_out: bool = typer.Option(False, "--json", help="Print the report summary as one JSON line."),
    min_f1: float | None = typer.Option(None, "--min-f1", help="Exit 1 when the F1 is below this."),
    vote: int = typer.Option(1, "--vote", help="Multi-frame voting window (frame sequences)."),
    segment_method: str = typer.Option("auto", "--segment", help="Segmentation: auto, plane or tables."),
    min_confidence: float | None = min_confidence_option(),
    config: Path | None = typer.Option(None, "--config", help="TOML file: the method's table (vfh, "
                                       "fpfh_hue, ...), describe and segment tables."),
    file_normals: bool = typer.Option(False, "--file-normals", help="Use the normals stored in view "
                                      "files instead of estimating them."),
    no_plots: bool = typer.Option(False, "--no-plots", help="Skip the PNG plots."),
    jobs: int = typer.Option(0, "--jobs", "-j", help="Worker processes for scene datasets (0: one per "
                             "core, at most 4; 1: none)."),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Run the scene work on this Dask cluster "
                                         "(tcp://HOST:8786; needs kinrec\\[dask]); see docs/scale.md."),
    depth_scale: float | None = depth_scale_option(),
    intrinsics: str | None = intrinsics_option(),
    camera: Path | None = camera_option(),
    strict: bool = strict_option(),
) -> None:
    apply_read_options(depth_scale, intrinsics, camera, strict)
    from kinrec.config import read_config
    from kinrec.evaluate.report import write_report
    from kinrec.evaluate.runner import EvalOptions
    from kinrec.evaluate.splits import parse_split
    from kinrec.recognize import get_method, load_method_configs

    method = resolve_method(method)  # an unknown name fails first
    if not dataset.exists():
        raise InputError("dataset not found", dataset)
    parsed_split = parse_split(split) if split else None
    spec = get_method(method)
    file = read_config(config) if config is not None else None  # once: it may be a pipe
    overrides = method_overrides(spec.config, {"min_confidence": min_confidence})
    models = None
    stats: dict = {}
    if parsed_split is None:
        if db is None:
            raise InputError("give --db DB to score a database, or --split to train per fold")
        models = method_models(spec, db, spec.load_config(file, overrides))
        stats = models.stats
    elif db is not None:
        note("--split builds the models per fold; --db is not used")
    cfgs = load_method_configs(method, file, stats, overrides)
    names = frozenset(n.strip() for n in (unknown or "").split(",") if n.strip())
    options = EvalOptions(method=method, split=parsed_split, unknown=names, gt_masks=gt_masks,
                          vote=vote if vote > 1 else None, groundtruth=groundtruth, config=cfgs.pipeline,
                          describe=cfgs.describe, segment_method=segment_method, segment_config=cfgs.segment,
                          use_file_normals=file_normals, scheduler=scheduler,
                          n_jobs=jobs if jobs > 0 else max(1, min(4, os.cpu_count() or 1)))
    out_dir = out if out is not None else Path.cwd() / f"evaluate_{dataset.resolve().name}"
    run = _run_with_progress(dataset, models, options, quiet=json_out)
    # evaluate_dataset refuses a run that scored no frame (exit 2), so an empty report is never written.
    report = write_report(run, out_dir, plots=not no_plots)
    s = report["summary"]
    if json_out:
        emit_json({"summary": s, "out": str(out_dir), "files": report["files"]})
    else:
        _print_summary(report, out_dir)
    if min_f1 is not None:
        f1 = s["f1"]
        if f1 is None or f1 < min_f1:
            if not json_out:
                shown = "undefined" if f1 is None else f"{f1:.3f}"
                console.print(f"[red]F1 {shown} is below --min-f1 {min_f1}[/]")
            raise typer.Exit(1)


def _run_with_progress(dataset: Path, models, options, *, quiet: bool):  # noqa: ANN001, ANN202
    from kinrec.evaluate.runner import evaluate_dataset

    if quiet or not sys.stderr.isatty():
        return evaluate_dataset(dataset, models=models, options=options)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=err_console, transient=True) as bar:
        tasks: dict[str, int] = {}

        def progress(stage: str, done: int, total: int) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(stage, total=total)
            bar.update(tasks[stage], completed=done, total=total)

        return evaluate_dataset(dataset, models=models, options=options, progress=progress)


def _print_summary(report: dict, out_dir: Path) -> None:
    from kinrec.evaluate.report import format_figure as fmt

    s, idn = report["summary"], report["identity"]
    head = (f"[bold]{Path(report['dataset']).name}[/] ({report['kind']}), {report['method']}, "
            f"split {report['split'] or 'database'}: {s['n_frames']} frames, {report['n_folds']} fold(s), "
            f"{s['wall_s']:.1f} s")
    console.print(head)
    table = plain_table("Summary")
    for col in ("precision", "recall", "F1", "accuracy", "AUC", "AP", "macro F1", "TP", "FP", "FN"):
        table.add_column(col, justify="right")
    table.add_row(*[fmt(s[k]) for k in ("precision", "recall", "f1", "accuracy", "auc", "ap", "macro_f1")],
                  str(idn["tp"]), str(idn["fp"]), str(idn["fn"]))
    console.print(table)
    fpb, fnb = idn["fp_breakdown"], idn["fn_breakdown"]
    console.print(f"FP: {fpb['unmatched']} unmatched, {fpb['on_known_object']} on known, "
                  f"{fpb['on_unknown_object']} on unknown objects.  "
                  f"FN: {fnb['not_segmented']} not segmented, "
                  f"{fnb['reported_unknown']} reported unknown, {fnb['wrong_name']} wrong name.")
    if "segmentation" in report:
        sg = report["segmentation"]
        console.print(f"Segmentation: F1 {fmt(sg['f1'])} (P {fmt(sg['precision'])}, "
                      f"R {fmt(sg['recall'])}, "
                      f"mean IoU {fmt(sg['mean_iou'])}); naming accuracy on matched known objects "
                      f"{fmt(report['accuracy_given_segmentation']['accuracy'])}.")
    if report.get("pose_recall"):
        pr = report["pose_recall"]
        console.print(f"Pose recall (ADD-S < 0.1 d) {fmt(pr['recall'])} of {pr['n']} correctly named "
                      f"objects with a ground-truth pose ({fmt(pr['recall_of_known_gt'])} of all known); "
                      f"median ADD-S {fmt(pr['adds_rel_median'])} d, ADD {fmt(pr['add_rel_median'])} d.")
    bins = plain_table("By object distance")
    for col in ("distance (m)", "known GT", "TP", "recall", "named", "precision", "F1"):
        bins.add_column(col, justify="right")
    for b in report["distance_bins"]:
        bins.add_row(b["bin"], str(b["n_known_gt"]), str(b["tp"]), fmt(b["recall"]), str(b["n_named"]),
                     fmt(b["precision"]), fmt(b["f1"]))
    console.print(bins)
    timing = plain_table("Timing per frame (ms)")
    for col in ("stage", "mean", "std", "min", "max", "fps"):
        timing.add_column(col, justify="right")
    for k, v in report["timing_ms"].items():
        timing.add_row(k, fmt(v["mean"], 1), fmt(v["std"], 1), fmt(v["min"], 1), fmt(v["max"], 1),
                       fmt(v["fps"], 2))
    console.print(timing)
    bt = report["descriptor_distance"]["best_f1_threshold"]
    console.print(f"Best F1 over a distance threshold: {fmt(bt['f1'])} at t = {fmt(bt['threshold'], 2)}.")
    for n in report["notes"][:8]:
        note(n)
    if len(report["notes"]) > 8:
        note(f"... {len(report['notes']) - 8} more notes in report.json")
    console.print(f"Wrote {out_dir}/report.json, report.md and {len(report['files']) - 2} more file(s).")

