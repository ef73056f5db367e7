"""Print a descriptor of whole object views (PCD files).

Descriptors: vfh (308 bins, the VFH paper's binning), vfh-pcl (308, PCL 1.13's
binning), crh (90, camera roll histogram), fpfh-hue (255: VFH bins 0-134 and a
120-bin saturation-weighted hue histogram; needs colour), hs-hist (30 x 32
hue-saturation histogram, flattened; needs colour); hough-spectrum (180 / --step
bins: the Hough spectrum of the object's contour, max 1) and color-spectrum (36 hue
| 16 saturation | 16 intensity bins; needs colour), Mateo Sanguino & Ponce Gomez.

Each VIEW is read and its NaN points dropped; normals come from the file
(normal_x/y/z) or are estimated at --radius (PCL's NormalEstimation; 0.015 m as
PCL's pcl_vfh_estimation). Points whose normal is not finite are dropped
before the descriptor, as PCL does. With --json: one line per view with file,
descriptor, n_points (the points used), normals and values.

The two spectra take any frame (an RGB-D pair, an organised PCD, a Washington crop
with its mask, a segmented PCD); the object is the pixels in the distance window
[--near, --far] (metres) when given, else the table-top segmentation's object
nearest the camera (all points of an unorganised view); --step (degrees, 1-10) and
--points (contour points P, 50 or more) are the paper's trade-off. With --json they
print file, descriptor, n_pixels, n_contour_points, step, points and values.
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


SPECTRA = ("hough-spectrum", "color-spectrum")


def _describe_spectrum(path: Path, descriptor: str, near: float | None, far: float | None, step: float,
                       points: int) -> dict:
    from kinrec.io import load_frame
    from kinrec.recognize.hough import describe_spectrum

    rec = describe_spectrum(load_frame(path), descriptor, near=near, far=far, step=step, points=points)
    return {"file": str(path)} | rec | {"n_points": rec["n_pixels"], "normals": None}


def command(
    views: list[Path] = typer.Argument(..., metavar="VIEW...",
                                       help="Object views (PCD files; for the spectra any frame file)."),
    descriptor: str = typer.Option("vfh", "--descriptor", "-d", help="One of the descriptors above."),
    normals: str = typer.Option("auto", "--normals",
                                help="file, estimate, or auto (the file's when it has them)."),
    radius: float = typer.Option(0.015, "--radius", help="Normal estimation radius (m)."),
    near: float = typer.Option(None, "--near", help="Spectra: nearest object depth (m)."),
    far: float = typer.Option(None, "--far", help="Spectra: farthest object depth (m)."),
    step: float = typer.Option(5.0, "--step", help="hough-spectrum: theta step (degrees, 1-10)."),
    points: int = typer.Option(100, "--points", help="hough-spectrum: contour points sampled (>= 50)."),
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

    if descriptor not in DESCRIPTORS + SPECTRA:
        raise typer.BadParameter(f"{descriptor!r} is not one of {', '.join(DESCRIPTORS + SPECTRA)}",
                                 param_hint="--descriptor")
    if normals not in NORMAL_SOURCES:
        raise typer.BadParameter(f"{normals!r} is not one of {', '.join(NORMAL_SOURCES)}",
                                 param_hint="--normals")
    if not (math.isfinite(radius) and radius > 0):
        raise typer.BadParameter(f"must be a finite number > 0, got {radius}", param_hint="--radius")
    if not 1.0 <= step <= 10.0 or abs(180.0 / step - round(180.0 / step)) > 1e-9:
        raise typer.BadParameter("must divide 180 and lie within 1-10 degrees", param_hint="--step")
    if points < 50:
        raise typer.BadParameter("must be >= 50", param_hint="--points")
    if near is not None and far is not None and not near < far:
        raise typer.BadParameter("must be below --far", param_hint="--near")
    records = []
    for path in views:
        if descriptor in SPECTRA:
            record = _describe_spectrum(path, descriptor, near, far, step, points)
        else:
            record = _describe(path, descriptor, normals, radius, max_points)
        record["values"] = [float(x) for x in np.asarray(record["values"], dtype=np.float64)]
        if json_lines and descriptor in SPECTRA:
            emit_json({k: v for k, v in record.items() if k not in ("normals", "n_points")})
        elif json_lines:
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
