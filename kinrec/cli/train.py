"""Learn objects from views into an HDF5 model database.

DATASET is a folder per object (view PCDs or RGB-D pairs; a whole-scene view is reduced to the
object nearest the camera), the Washington RGB-D layout (category/instance/...), or annotated scenes
(DATASET/groundtruth.json or --groundtruth FILE: each annotated object's mask is one view).
"""

from __future__ import annotations

import math
from pathlib import Path

import typer
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    Task,
    TextColumn,
    TimeRemainingColumn,
)
from rich.text import Text

from kinrec.cli.console import console, emit_json, note
from kinrec.cli.input_options import (
    apply_read_options,
    camera_option,
    depth_scale_option,
    intrinsics_option,
    strict_option,
)
from kinrec.errors import InputError


def command(
    dataset: Path = typer.Argument(..., help="Dataset folder (with --mesh: where the rendered views go)."),
    db: Path = typer.Option(..., "--db", help="Model database (HDF5) to create or extend."),
    append: bool = typer.Option(False, "--append", help="Add to an existing database."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing database (without it, and "
                                   "without --append, an existing database is an error)."),
    groundtruth: Path | None = typer.Option(None, "--groundtruth", help="Ground-truth file of annotated scenes."),
    jobs: int = typer.Option(0, "--jobs", "-j", help="Worker processes (0: one per core, at most 4)."),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Describe the views on this Dask cluster "
                                         "(tcp://HOST:8786; needs kinrec\\[dask]); see docs/scale.md."),
    binning: str = typer.Option("paper", "--binning", help="VFH binning: paper or pcl."),
    normals: str = typer.Option("estimate", "--normals", help="estimate, or file: use the PCDs' own normals."),
    radius: float = typer.Option(0.015, "--radius", help="Normal estimation radius (m)."),
    config: Path | None = typer.Option(None, "--config", help="TOML file with a \\[describe] table."),
    mesh: list[str] = typer.Option([], "--mesh", help="Render views of this mesh file or built-in model "
                                   "(box, can, mug, bowl, bottle, book) into DATASET first; repeatable."),
    mesh_views: int = typer.Option(80, "--mesh-views", help="Views rendered per --mesh (kinrec render --views)."),
    methods: str | None = typer.Option(None, "--methods", help="Train for these --method names only, "
                                       "comma-separated (e.g. vfh,fpfh-hue): store only the descriptors "
                                       "they need and run only their calibrations (the fused combiner "
                                       "only with fused); with --append, also those the database was "
                                       "trained for. Default: every method."),
    json_out: bool = typer.Option(False, "--json", help="Print a JSON summary line."),
    depth_scale: float | None = depth_scale_option(),
    intrinsics: str | None = intrinsics_option(),
    camera: Path | None = camera_option(),
    strict: bool = strict_option(),
) -> None:
    apply_read_options(depth_scale, intrinsics, camera, strict)
    from kinrec.config import load_config, read_config
    from kinrec.recognize.config import DescribeConfig
    from kinrec.recognize.registry import get_method, parse_methods
    from kinrec.recognize.training import train_database

    chosen = parse_methods(methods)  # an unknown name fails before anything is read or rendered
    if binning not in ("paper", "pcl"):
        raise InputError(f"--binning must be paper or pcl, not {binning!r}")
    if normals not in ("estimate", "file"):
        raise InputError(f"--normals must be estimate or file, not {normals!r}")
    if not (math.isfinite(radius) and radius > 0):  # scipy takes |r|: -1 would train at 1 m
        raise typer.BadParameter(f"must be a finite number > 0, got {radius}", param_hint="--radius")
    file = read_config(config) if config is not None else None  # once: it may be a pipe
    cfg = load_config(DescribeConfig, file, "describe", {"binning": binning, "normal_radius": radius},
                      positive=("normal_radius",))
    # a method's table may ask for more descriptors (color-hist's keypoints = "orb" stores ORB too)
    method_configs = ({n: get_method(n).load_config(file) for n in chosen}
                      if chosen is not None and file is not None else None)
    if mesh:
        from kinrec.render import model_or_mesh, render_views

        for spec in mesh:  # the same views `kinrec render SPEC --out DATASET` writes
            render_views(model_or_mesh(spec), dataset, views=mesh_views)
    with Progress(TextColumn("[bold]describing"), BarColumn(), MofNCompleteColumn(), RateColumn(),
                  TimeRemainingColumn(), console=console, transient=True,
                  disable=json_out or not console.is_terminal) as bar:
        task = bar.add_task("views", total=None)
        done = train_database(dataset, db, describe=cfg, append=append, groundtruth=groundtruth, n_jobs=jobs,
                              use_file_normals=normals == "file",
                              on_jobs=lambda n: bar.update(task, total=n),
                              progress=lambda k: bar.advance(task, k), scheduler=scheduler,
                              overwrite=overwrite, methods=chosen, method_configs=method_configs)
    skipped = done.skipped
    summary = {"db": str(db), "views_added": done.views_added, "views_total": done.views_total,
               "objects": done.objects, "skipped": len(skipped),
               "skipped_reasons": _reasons(skipped), "seconds": round(done.seconds, 3),
               "views_per_second": round(done.views_added / max(done.describe_seconds, 1e-9), 1),
               "thresholds": {k: v for k, v in done.stats.items() if isinstance(v, float)},
               "views_replaced": done.replaced,
               "methods": list(done.methods) if done.methods is not None else "all"}
    if json_out:
        emit_json(summary)
        return
    if done.replaced:
        note(f"replaced the {'damaged database' if done.replaced < 0 else f'{done.replaced} views'} in {db}")
    for path, reason in skipped[:10]:
        note(f"skipped {path}: {reason}")
    if len(skipped) > 10:
        note(f"... and {len(skipped) - 10} more skipped")
    scope = f" for {','.join(done.methods)}" if done.methods is not None else ""
    console.print(f"[bold green]trained[/] {done.views_added} views of {done.objects} objects into {db}{scope} "
                  f"in {done.seconds:.1f} s ({summary['views_per_second']} views/s); "
                  f"{len(skipped)} skipped" + (f" ({_reason_text(skipped)})" if skipped else ""))


class RateColumn(ProgressColumn):
    """Views described per second (rich's own speed columns count bytes)."""

    def render(self, task: Task) -> Text:
        return Text(f"{task.speed:.1f} views/s" if task.speed else "", style="progress.data.speed")


def _reasons(skipped: list[tuple[str, str]]) -> dict[str, int]:
    out: dict[str, int] = {}
    for _, reason in skipped:
        key = reason.split(" (")[0]
        out[key] = out.get(key, 0) + 1
    return out


def _reason_text(skipped: list[tuple[str, str]]) -> str:
    return "; ".join(f"{n} x {r}" for r, n in _reasons(skipped).items())
