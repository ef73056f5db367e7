"""The model database as text: one block per view with every field and descriptor value.

Like the ``.mdl`` model files of the RoboCup thesis: a header (path, format, counts, descriptor keys,
the calibration figures), then ``[view <id>]`` blocks of ``field: value`` lines. Floats are written
as the shortest text that reads back to the same value, so the dump is exact.
"""

from __future__ import annotations

import json
import os
from typing import IO, Any

import numpy as np

from kinrec.errors import DatabaseError
from kinrec.io import atomic

__all__ = ["export_text", "write_text"]


def export_text(out: str | os.PathLike[str] | IO[str], info: dict[str, Any], stats: dict[str, Any],
                raw: dict[str, Any]) -> None:
    """Write the dump to a path or an open text stream (such as ``sys.stdout``).

    Parameters
    ----------
    out : path-like or text stream
        Where to write; a path is created or replaced atomically (never left half-written).
    info, stats, raw : dict
        ``ModelDB.info()``, ``ModelDB.stats`` and every dataset as read by ``ModelDB`` (``views``:
        column -> (V, ...) array, ``descriptors``: key -> (V, D) float32, ``offsets``: (V + 1,) int64).

    Raises
    ------
    DatabaseError
        The file cannot be written (naming it).
    """
    if hasattr(out, "write"):
        write_text(out, info, stats, raw)  # type: ignore[arg-type]
        return
    try:  # written aside and renamed: a failure (a full disk) leaves no partial dump
        with atomic.replacing(out) as tmp, open(tmp, "w", encoding="utf-8") as stream:  # type: ignore[arg-type]
            write_text(stream, info, stats, raw)
    except OSError as exc:
        raise DatabaseError(f"cannot write export: {exc.strerror or exc}", out) from None  # type: ignore[arg-type]


def _line(text: object) -> str:
    """A free-text field on one line of the dump."""
    return str(text).replace("\\", "\\\\").replace("\n", "\\n").replace("\r", "\\r")


def _fmt(values: np.ndarray) -> str:
    """Shortest text that reads back to the same float32 / float64 value (numpy scalar ``str``)."""
    return " ".join(str(x) for x in np.ravel(values))


def write_text(out: IO[str], info: dict[str, Any], stats: dict[str, Any], raw: dict[str, Any]) -> None:
    """Write the dump to an open text stream (see ``export_text`` for the arguments)."""
    v = raw["views"]
    w = out.write
    w(f"# kinrec model database {info['path']}\n")
    w(f"# format {info['format']} schema {info['schema_version']}; {info['n_views']} views of "
      f"{info['n_objects']} objects; created {info['created']}, modified {info['modified']}\n")
    w("# descriptors: " + (", ".join(f"{k} ({d})" for k, d in info["descriptors"].items()) or "none") + "\n")
    w(f"stats: {json.dumps(stats, sort_keys=True)}\n")
    offsets = raw["offsets"]
    for i in range(len(v["view_id"])):
        w("\n")
        w(f"[view {int(v['view_id'][i])}]\n")
        w(f"name: {_line(v['name'][i])}\n")
        w(f"category: {_line(v['category'][i])}\n")
        w(f"color: {_line(v['color'][i])}\n")
        w(f"source: {_line(v['source'][i])}\n")
        w(f"time: {_line(v['time'][i])}\n")
        for key, value in json.loads(v["meta"][i]).items():
            w(f"meta.{_line(key)}: {_line(value)}\n")
        w(f"n_points: {int(v['n_points'][i])}\n")
        w(f"centroid: {_fmt(v['centroid'][i])}\n")
        w(f"size: {_fmt(v['size'][i])}\n")
        pose = v["pose"][i]
        w(f"pose: {'unknown' if np.isnan(pose).all() else _fmt(pose)}\n")
        w(f"cloud_points: {int(offsets[i + 1] - offsets[i])}"
          f"{' (with normals)' if v['has_normals'][i] else ''}\n")
        for key, values in raw["descriptors"].items():
            row = values[i]
            w(f"{key} ({len(row)}): {'absent' if np.isnan(row).all() else _fmt(row)}\n")
