"""Inspect and edit a model database: info, list, show, remove, export."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import typer
from rich.table import Table

from kinrec.cli.console import console, emit_json, note, plain_table
from kinrec.db import DESCRIPTOR_SIZES, ModelDB
from kinrec.errors import DatabaseError

app = typer.Typer(no_args_is_help=True)

_DB = typer.Argument(..., help="Model database (.h5) written by `kinrec train`.", show_default=False)
_JSON = typer.Option(False, "--json", help="Print JSON Lines (one record per line) for scripts.")


def _finite(values: np.ndarray) -> list[float | None]:
    """JSON has no NaN: non-finite values become null."""
    return [float(x) if np.isfinite(x) else None for x in np.ravel(values)]


@app.command("info")
def info(db: Path = _DB, json: bool = _JSON) -> None:
    """Summary of a database: schema, views, objects, descriptors, dates, size."""
    model_db = ModelDB(db)
    summary = model_db.info()
    stats = model_db.stats
    if json:
        emit_json(summary)
        return
    table = Table(show_header=False, box=None, pad_edge=False)
    table.add_column(style="bold")
    table.add_column()
    descriptors = ", ".join(f"{k} ({d})" for k, d in summary["descriptors"].items()) or "none"
    rows = [
        ("path", summary["path"]),
        ("schema", f"{summary['format']} {summary['schema_version']} (kinrec {summary['kinrec_version']})"),
        ("objects", str(summary["n_objects"])),
        ("views", str(summary["n_views"])),
        ("cloud points", f"{summary['n_cloud_points']}{' with normals' if summary['normals'] else ''}"),
        ("descriptors", descriptors),
        ("stats", _stats_line(stats)),
        ("created", summary["created"]),
        ("modified", summary["modified"]),
        ("size", f"{summary['size_bytes'] / 2**20:.2f} MiB"),
    ]
    for key, value in rows:
        table.add_row(key, value)
    console.print(table)


def _stats_line(stats: dict[str, Any]) -> str:
    """Numbers with their values, collections by size: `accept 40, unknown 63.9, lovo_mean (12)`."""
    parts = []
    for key, value in stats.items():
        if isinstance(value, bool | int | float):
            parts.append(f"{key} {value:g}" if isinstance(value, float) else f"{key} {value}")
        elif isinstance(value, dict | list):
            parts.append(f"{key} ({len(value)})")
        else:
            parts.append(f"{key} {value}")
    return ", ".join(parts) or "none"


@app.command("list")
def list_(db: Path = _DB, json: bool = _JSON) -> None:
    """The objects in a database: name, category, colour, number of views."""
    objects = ModelDB(db).list_objects()
    if json:
        for name, category, color, n_views in objects:
            emit_json({"name": name, "category": category, "color": color, "views": n_views})
        return
    if not objects:
        note(f"{db}: no objects")
        return
    table = plain_table()
    table.add_column("name")
    table.add_column("category")
    table.add_column("colour")
    table.add_column("views", justify="right")
    for name, category, color, n_views in objects:
        table.add_row(name, category, color or "-", str(n_views))
    console.print(table)


@app.command("show")
def show(db: Path = _DB, name: str = typer.Argument(..., help="Object name (see `kinrec db list`)."),
         json: bool = _JSON) -> None:
    """The stored views of one object: points, size, centroid, source (values: --json or `db export`)."""
    views = ModelDB(db).views_of(name)
    if not views:
        raise DatabaseError(f"no object named {name!r} (see `kinrec db list`)", db)
    if json:
        for i, v in enumerate(views):
            record: dict[str, Any] = {
                "name": v.name, "category": v.category, "color": v.color, "view": i,
                "source": v.source, "time": v.time, "n_points": v.n_points,
                "cloud_points": len(v.cloud), "normals": v.cloud_normals is not None,
                "centroid": _finite(v.centroid), "size": _finite(v.size),
                "pose": None if v.pose is None else _finite(v.pose),
                "meta": v.meta,
                "descriptors": {k: _finite(d) for k, d in v.descriptors.items()},
            }
            emit_json(record)
        return
    first = views[0]
    keys = _descriptor_order({k for v in views for k in v.descriptors})
    console.print(f"[bold]{first.name}[/bold]  category {first.category or '-'}  "
                  f"colour {first.color or '-'}  {len(views)} views  descriptors "
                  + (", ".join(f"{k} ({len(next(v.descriptors[k] for v in views if k in v.descriptors))})"
                               for k in keys) or "none"))
    table = plain_table()
    table.add_column("#", justify="right")
    table.add_column("points", justify="right")
    table.add_column("voxels", justify="right")
    table.add_column("size (cm)", no_wrap=True)
    table.add_column("centroid (m)", no_wrap=True)
    table.add_column("source", no_wrap=True)
    # File names in the table, their folder once above it (paths would not fit a terminal row).
    folders = {str(Path(v.source).parent) for v in views if v.source}
    one_folder = len(folders) == 1
    if one_folder:
        console.print(f"views from {folders.pop()}/")
    for i, v in enumerate(views):
        size = "×".join(f"{100 * x:.0f}" for x in v.size) if v.size is not None else "-"
        centroid = " ".join(f"{x:+.2f}" for x in v.centroid) if v.centroid is not None else "-"
        source = (Path(v.source).name if one_folder else v.source) if v.source else "-"
        table.add_row(str(i), str(v.n_points), str(len(v.cloud)), size, centroid, source)
    console.print(table)


def _descriptor_order(keys: set[str]) -> list[str]:
    """The standard descriptors in their usual order, then any newer keys alphabetically."""
    return [k for k in DESCRIPTOR_SIZES if k in keys] + sorted(keys - set(DESCRIPTOR_SIZES))


@app.command("remove")
def remove(db: Path = _DB, name: str = typer.Argument(..., help="Object to remove, with all its views.")
           ) -> None:
    """Remove an object and all its views (exit 2 if there is no such object)."""
    removed = ModelDB(db).remove(name)
    if removed == 0:
        raise DatabaseError(f"no object named {name!r} (see `kinrec db list`)", db)
    console.print(f"removed {removed} view{'s' if removed != 1 else ''} of {name} from {db}")


@app.command("export")
def export(db: Path = _DB,
           out: str = typer.Argument(..., help="Text file to write, or - for standard output.")) -> None:
    """Dump the database as text: per view its name, metainfo and every descriptor value."""
    model_db = ModelDB(db)
    if out == "-":
        model_db.export_text(sys.stdout)
        sys.stdout.flush()
        return
    model_db.export_text(out)
    note(f"wrote {model_db.info()['n_views']} views to {out}")
