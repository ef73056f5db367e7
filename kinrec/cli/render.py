"""Render Kinect-like RGB-D views of a mesh, or synthetic table scenes with exact ground truth.

kinrec render MESH|MODEL --out DIR: views on turntable rings (--elevations 30,45,60) or a viewing
sphere (--elevations sphere) into DIR/<name>/, a dataset kinrec train reads as is. MODEL is a
built-in object: box, can, mug, bowl, bottle, book.

kinrec render scene --objects A,B,... --out DIR [--count N] [--clutter low|high]: objects at random
poses on a textured table, photographed from 0.5-1.5 m looking down 20-50 degrees; writes
scene_NNN.pcd (label field), rgbd/ PNGs and groundtruth.json (masks and poses) for kinrec evaluate.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from kinrec.cli.console import console, emit_json
from kinrec.errors import InputError


def _resolution(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--resolution must be WIDTHxHEIGHT (e.g. 640x480), not {text!r}") from None
    if w < 8 or h < 8:
        raise InputError(f"--resolution {text} is too small")
    return w, h


def _intrinsics(resolution: str, intrinsics: str | None):  # noqa: ANN202 - kinrec.frame.Intrinsics
    from kinrec.frame import Intrinsics

    w, h = _resolution(resolution)
    if intrinsics is None:
        return Intrinsics().scaled(w, h)  # Kinect v1, square pixels kept
    try:
        fx, fy, cx, cy = (float(x) for x in intrinsics.split(","))
    except ValueError:
        raise InputError(f"--intrinsics must be fx,fy,cx,cy (pixels), not {intrinsics!r}") from None
    if fx <= 0 or fy <= 0:
        raise InputError("--intrinsics: focal lengths must be positive")
    return Intrinsics(fx, fy, cx, cy, w, h)


def _elevations(text: str) -> tuple[float, ...] | str:
    if text.strip() == "sphere":
        return "sphere"
    try:
        values = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise InputError(f"--elevations must be degrees separated by commas or 'sphere', not {text!r}") from None
    if not values or any(not -90 < v < 90 for v in values):
        raise InputError(f"--elevations must be between -90 and 90 degrees, got {text!r}")
    return values


def _distances(text: str, n: int) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if len(values) != n or not all(v > 0 for v in values) or list(values) != sorted(values):
        want = "one positive distance" if n == 1 else "MIN,MAX (positive, MIN <= MAX)"
        raise InputError(f"--distance must be {want} in metres, not {text!r}")
    return values


def _bar(label: str, quiet: bool) -> Progress:
    return Progress(TextColumn(f"[bold]{label}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                    console=console, transient=True, disable=quiet or not console.is_terminal)


def command(
    target: str = typer.Argument(..., metavar="MESH|MODEL|scene",
                                 help="A mesh file (PLY/OBJ/STL/GLB), a built-in model name, or 'scene'."),
    out: Path = typer.Option(..., "--out", help="Output folder."),
    views: int = typer.Option(80, "--views", help="Views of the mesh."),
    elevations: str = typer.Option("30,45,60", "--elevations", help="Ring elevations (degrees), or 'sphere'."),
    distance: str | None = typer.Option(None, "--distance",
                                        help="Camera distance (m): views 0.8; scene a range MIN,MAX (0.5,1.5) to the "
                                             "objects' centre, every object point also MIN-MAX deep."),
    resolution: str = typer.Option("640x480", "--resolution", help="Image size WIDTHxHEIGHT."),
    intrinsics: str | None = typer.Option(None, "--intrinsics", help="fx,fy,cx,cy (default: Kinect v1 scaled)."),
    noise: str = typer.Option("kinect", "--noise", help="kinect or none."),
    seed: int = typer.Option(0, "--seed", help="Random seed (noise, scene layouts, cameras)."),
    no_table: bool = typer.Option(False, "--no-table", help="Views: no turntable (object floating)."),
    scale: float = typer.Option(1.0, "--scale", help="Mesh units to metres (0.001 for millimetres)."),
    objects: str | None = typer.Option(None, "--objects", help="scene: meshes or built-in names, comma separated."),
    count: int = typer.Option(10, "--count", help="scene: number of scenes."),
    clutter: str = typer.Option("low", "--clutter", help="scene: low (apart) or high (touching, stacked)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON line per object / scene set."),
    jobs: int = typer.Option(0, "--jobs", "-j", help="Views: views rendered at once (0: one per core, at most 4); "
                             "the files are the same for any value."),
) -> None:
    from kinrec.render.models import model_or_mesh

    intr = _intrinsics(resolution, intrinsics)
    if target == "scene":
        from kinrec.render.scenes import SceneConfig, render_scenes

        if not objects:
            raise InputError("render scene needs --objects A,B,... (mesh files or built-in model names)")
        meshes = [model_or_mesh(s.strip(), scale=scale) for s in objects.split(",") if s.strip()]
        config = SceneConfig(distance=_distances(distance or "0.5,1.5", 2))
        with _bar("rendering scenes", json_out) as bar:
            task = bar.add_task("scenes", total=count)
            gt = render_scenes(meshes, out, count=count, clutter=clutter, seed=seed, intrinsics=intr,
                               noise=noise, config=config, progress=lambda k: bar.advance(task, k))
        summary = {"out": str(out), "scenes": count, "objects": [m.name for m in meshes], "clutter": clutter,
                   "groundtruth": str(gt)}
        if json_out:
            emit_json(summary)
        else:
            console.print(f"[bold green]rendered[/] {count} scenes of {len(meshes)} objects ({clutter} clutter) "
                          f"into {out}; ground truth {gt}")
        return
    if objects is not None:
        raise InputError("--objects is for 'kinrec render scene'; give one mesh or model name instead")
    from kinrec.render.views import render_views, view_workers_for

    # The worker processes start first: their interpreter and Open3D start-up overlaps loading the
    # mesh and this process's own Open3D start-up.
    with view_workers_for(views, jobs) or contextlib.nullcontext() as workers:
        mesh = model_or_mesh(target, scale=scale)
        elev = _elevations(elevations)
        with _bar(f"rendering {mesh.name}", json_out) as bar:
            task = bar.add_task("views", total=views)
            result = render_views(mesh, out, views=views, elevations=elev,
                                  distance=_distances(distance or "0.8", 1)[0], intrinsics=intr, noise=noise,
                                  seed=seed, table=not no_table, progress=lambda k: bar.advance(task, k), jobs=jobs,
                                  workers=workers)
    rate = len(result.stems) / max(result.wall_seconds, 1e-9)  # wall clock, files included
    summary = {"object": mesh.name, "folder": str(result.folder), "views": len(result.stems),
               "views_per_second": round(rate, 1), "noise": noise}
    if json_out:
        emit_json(summary)
    else:
        console.print(f"[bold green]rendered[/] {len(result.stems)} views of {mesh.name} into {result.folder} "
                      f"({rate:.1f} views/s, files included)")
