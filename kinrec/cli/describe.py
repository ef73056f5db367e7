"""Print a descriptor of whole object views (PCD files).

Descriptors: vfh (308 bins, the VFH paper's binning), vfh-pcl (308, PCL 1.13's
binning), crh (90, camera roll histogram), fpfh-hue (255: VFH bins 0-134 and a
120-bin saturation-weighted hue histogram; needs colour), hs-hist (30 x 32
hue-saturation histogram, flattened; needs colour).

Each VIEW is read and its NaN points dropped; normals come from the file
(normal_x/y/z) or are estimated at --radius (PCL's NormalEstimation; 0.015 m as
PCL's pcl_vfh_estimation). Points whose normal is not finite are dropped
before the descriptor, as PCL does. With --json: one line per view with file,
descriptor, n_points (the points used), normals and values.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import typer

from kinrec.cli.console import console, emit_json
from kinrec.cli.input_options import (
    apply_read_options,
    camera_option,
    depth_scale_option,
    intrinsics_option,
    strict_option,
)

# A 640x480 frame has 307,200 points; a view above this is reduced (``reduce_points``) unless told not to.
MAX_POINTS = 310_000


def _describe(path: Path, descriptor: str, normals_from: str, radius: float, max_points: int = 0) -> dict:
    from kinrec.cli.console import note
    from kinrec.io import load_frame
    from kinrec.recognize.description import describe_whole_view, reduce_points

    frame = load_frame(path)
    reduced, leaf = reduce_points(frame, max_points)
    if leaf is not None:
        note(f"{path}: {int(frame.finite_mask.sum())} points reduced to {len(reduced)} by a {leaf * 1000:g} mm voxel "
             f"grid (above --max-points {max_points}; --max-points 0 keeps every point)")
    d = describe_whole_view(reduced, descriptor, normals_from, radius)
    return {"file": str(path), "descriptor": descriptor, "n_points": d.n_points, "normals": d.normals,
            "values": d.values}


def command(
    views: list[Path] = typer.Argument(..., metavar="VIEW...", help="Object views (PCD files)."),
    descriptor: str = typer.Option("vfh", "--descriptor", "-d", help="One of the descriptors above."),
    normals: str = typer.Option("auto", "--normals",
                                help="file, estimate, or auto (the file's when it has them)."),
    radius: float = typer.Option(0.015, "--radius", help="Normal estimation radius (m)."),
    json_lines: bool = typer.Option(False, "--json", help="One JSON line per view instead of a table."),
    depth_scale: float | None = depth_scale_option(),
    intrinsics: str | None = intrinsics_option(),
    camera: Path | None = camera_option(),
    strict: bool = strict_option(),
    max_points: int = typer.Option(MAX_POINTS, "--max-points",
                                   help="Views with more points are voxel-reduced first, with a note (0: never)."),
) -> None:
    apply_read_options(depth_scale, intrinsics, camera, strict)
    from kinrec.recognize.description import NORMAL_SOURCES
    from kinrec.recognize.description import VIEW_DESCRIPTORS as DESCRIPTORS

    if descriptor not in DESCRIPTORS:
        raise typer.BadParameter(f"{descriptor!r} is not one of {', '.join(DESCRIPTORS)}",
                                 param_hint="--descriptor")
    if normals not in NORMAL_SOURCES:
        raise typer.BadParameter(f"{normals!r} is not one of {', '.join(NORMAL_SOURCES)}",
                                 param_hint="--normals")
    if not (math.isfinite(radius) and radius > 0):
        raise typer.BadParameter(f"must be a finite number > 0, got {radius}", param_hint="--radius")
    records = []
    for path in views:
        record = _describe(path, descriptor, normals, radius, max_points)
        record["values"] = [float(x) for x in np.asarray(record["values"], dtype=np.float64)]
        if json_lines:
            emit_json({k: v for k, v in record.items() if k != "normals"} | {"normals": record["normals"]})
        else:
            records.append(record)
    if records:
        _print_table(records)


def _print_table(records: list[dict]) -> None:
    from rich.table import Table

    table = Table(box=None, pad_edge=False)
    table.add_column("file", no_wrap=True, overflow="ellipsis", max_width=30)
    for name in ("descriptor", "points", "normals"):
        table.add_column(name, no_wrap=True)
    table.add_column("bins", no_wrap=True)
    for r in records:
        v = np.asarray(r["values"])
        top = int(np.argmax(v)) if v.size else 0
        summary = f"{v.size}, max {v[top]:.3g} @{top}" if v.size else "none"
        table.add_row(Path(r["file"]).name, r["descriptor"], str(r["n_points"]), r["normals"] or "-",
                      summary)
    console.print(table)
