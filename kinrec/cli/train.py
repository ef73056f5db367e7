"""Learn objects from views into an HDF5 model database.

DATASET is a folder per object (view PCDs or RGB-D pairs; a whole-scene view is reduced to the
object nearest the camera), the Washington RGB-D layout (category/instance/...), or annotated scenes
(DATASET/groundtruth.json or --groundtruth FILE: each annotated object's mask is one view).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from kinrec.cli.console import console, emit_json, note
from kinrec.errors import InputError


def command(
    dataset: Path = typer.Argument(..., help="Dataset folder."),
    db: Path = typer.Option(..., "--db", help="Model database (HDF5) to create or extend."),
    append: bool = typer.Option(False, "--append", help="Add to an existing database instead of replacing it."),
    groundtruth: Path | None = typer.Option(None, "--groundtruth", help="Ground-truth file of annotated scenes."),
    jobs: int = typer.Option(0, "--jobs", "-j", help="Worker processes (0: one per core, at most 4)."),
    binning: str = typer.Option("paper", "--binning", help="VFH binning: paper or pcl."),
    normals: str = typer.Option("estimate", "--normals", help="estimate, or file: use the PCDs' own normals."),
    radius: float = typer.Option(0.015, "--radius", help="Normal estimation radius (m)."),
    config: Path | None = typer.Option(None, "--config", help="TOML file with a \\[describe] table."),
    json_out: bool = typer.Option(False, "--json", help="Print a JSON summary line."),
) -> None:
    from kinrec.config import load_config
    from kinrec.db import ModelDB, ModelViews
    from kinrec.recognize.calibration import calibrate_arrays
    from kinrec.recognize.config import DescribeConfig
    from kinrec.recognize.training import (
        default_jobs,
        describe_jobs,
        jobs_from_folders,
        jobs_from_groundtruth,
    )

    if not dataset.exists():
        raise InputError("dataset not found", dataset)
    if binning not in ("paper", "pcl"):
        raise InputError(f"--binning must be paper or pcl, not {binning!r}")
    if normals not in ("estimate", "file"):
        raise InputError(f"--normals must be estimate or file, not {normals!r}")
    if not (math.isfinite(radius) and radius > 0):  # scipy takes |r|: -1 would train at 1 m
        raise typer.BadParameter(f"must be a finite number > 0, got {radius}", param_hint="--radius")
    cfg = load_config(DescribeConfig, config, "describe", {"binning": binning, "normal_radius": radius},
                      positive=("normal_radius",))
    t0 = time.perf_counter()
    gt = groundtruth
    if gt is None and dataset.is_dir():
        from kinrec.evaluate.groundtruth import find_groundtruth

        gt = find_groundtruth(dataset)
    if gt is not None:
        view_jobs, skipped = jobs_from_groundtruth(gt, dataset), []
    else:
        view_jobs, skipped = jobs_from_folders(dataset)
    if not view_jobs:
        raise InputError("no training views found (expected a folder per object, the Washington layout, "
                         "or a groundtruth.json)", dataset)
    n_jobs = jobs or default_jobs()
    with Progress(TextColumn("[bold]describing"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                  console=console, transient=True, disable=json_out or not console.is_terminal) as bar:
        task = bar.add_task("views", total=len(view_jobs))
        result = describe_jobs(view_jobs, cfg, n_jobs=n_jobs, use_file_normals=normals == "file",
                               progress=lambda k: bar.advance(task, k))
    skipped += result.skipped
    if not result.records:
        raise InputError(f"none of the {len(view_jobs)} views could be described "
                         f"(first problem: {skipped[0][1] if skipped else 'unknown'})", dataset)
    t_describe = time.perf_counter() - t0
    store = ModelDB(db) if append and db.exists() else ModelDB.create(db, overwrite=True)
    # Calibrate on old + new views, then write views and thresholds in one atomic step.
    new = ModelViews.from_records(result.records)
    old = store.load() if append else None
    if old is not None and len(old):
        names = np.concatenate([old.names, new.names])
        descs = {k: np.concatenate([old.descriptors[k], v]) for k, v in new.descriptors.items()
                 if k in old.descriptors}
    else:
        names, descs = new.names, new.descriptors
    stats = calibrate_arrays(descs, names)
    stats["describe_binning"] = cfg.binning
    store.append(result.records, stats=stats)
    elapsed = time.perf_counter() - t0
    objects = store.list_objects()
    summary = {"db": str(db), "views_added": len(result.records), "views_total": len(names),
               "objects": len(objects), "skipped": len(skipped),
               "skipped_reasons": _reasons(skipped), "seconds": round(elapsed, 3),
               "views_per_second": round(len(result.records) / max(t_describe, 1e-9), 1),
               "thresholds": {k: v for k, v in stats.items() if isinstance(v, float)}}
    if json_out:
        emit_json(summary)
        return
    for path, reason in skipped[:10]:
        note(f"skipped {path}: {reason}")
    if len(skipped) > 10:
        note(f"... and {len(skipped) - 10} more skipped")
    console.print(f"[bold green]trained[/] {len(result.records)} views of {len(objects)} objects into {db} "
                  f"in {elapsed:.1f} s ({summary['views_per_second']} views/s); "
                  f"{len(skipped)} skipped" + (f" ({_reason_text(skipped)})" if skipped else ""))


def _reasons(skipped: list[tuple[str, str]]) -> dict[str, int]:
    out: dict[str, int] = {}
    for _, reason in skipped:
        key = reason.split(" (")[0]
        out[key] = out.get(key, 0) + 1
    return out


def _reason_text(skipped: list[tuple[str, str]]) -> str:
    return "; ".join(f"{n} x {r}" for r, n in _reasons(skipped).items())
