"""Appends that do not rewrite what is stored: one shard file per append batch, joined by HDF5
virtual datasets in the small main file.

Measured in ``bench/bench_scale.py`` against extending the HDF5 datasets in place (no journal: a kill
while HDF5 flushes its metadata can leave a file that does not open) and against copying the whole
file per write (what every write did before: ~22 kB per stored view copied).

Layout (schema 2)::

    NAME.h5                 the main file: attrs, /stats, /clouds/offsets (V + 1,) int64 (global),
                            and every other dataset of the schema-1 layout as a *virtual* dataset
                            (``h5py.VirtualLayout``) concatenating the shards' rows in order; views a
                            shard lacks a descriptor for read as NaN (the virtual dataset's fill).
                            attrs["shards"]: JSON manifest, one entry per shard: file, rows, points,
                            descriptors {key: width}, normals (bool).
    NAME.h5.shards/<first view id>.h5
                            one append batch each, itself a complete schema-1 file (its own offsets
                            start at 0); never modified once written.

An append writes its batch to a new shard (temp file, fsync, rename), then replaces the main file
(a few kB of mappings) atomically: a writer killed at any moment leaves the old or the new complete
database, and nothing stored is copied, so the time does not grow with the database. Readers need no
change: the virtual datasets read through to the shards (relative paths, found beside the main file).
A schema-1 file with its rows inline becomes the first shard by a hard link (no copy) on its first
append. Shard files no manifest lists (a writer killed between its shard and its commit, or shards
replaced by ``remove``) are deleted by the next writer, under the lock.
"""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path
from typing import Any

import h5py
import numpy as np

# The per-view and per-point datasets of a shard, with their row shapes and dtypes (schema 1).
_STR = h5py.string_dtype("utf-8")
VIEW_COLUMNS: dict[str, tuple[tuple[int, ...], Any, Any]] = {
    "view_id": ((), np.int64, None),
    "name": ((), _STR, None), "category": ((), _STR, None), "color": ((), _STR, None),
    "source": ((), _STR, None), "time": ((), _STR, None), "meta": ((), _STR, None),
    "centroid": ((3,), np.float64, None), "size": ((3,), np.float64, None),
    "n_points": ((), np.int64, None), "pose": ((4, 4), np.float64, np.nan),
    "has_normals": ((), np.bool_, None),
}


def shard_dir(target: Path) -> Path:
    """The folder of ``target``'s shards: ``NAME.h5.shards`` beside it."""
    return target.with_name(target.name + ".shards")


def manifest(f: h5py.File) -> list[dict[str, Any]] | None:
    """The shard manifest of an open main file, or None for a file holding its rows inline."""
    text = f.attrs.get("shards")
    if text is None:
        return None
    return json.loads(text.decode() if isinstance(text, bytes) else str(text))


def entry_of(path: Path, name: str) -> dict[str, Any]:
    """Manifest entry describing the shard file at ``path`` (stored under ``name``)."""
    with h5py.File(path, "r") as s:
        return {"file": name, "rows": int(s["views/view_id"].shape[0]),
                "points": int(s["clouds/points"].shape[0]),
                "descriptors": {k: int(ds.shape[1]) for k, ds in s["descriptors"].items()},
                "normals": "normals" in s["clouds"],
                # the shard's text checksums, checked through the main file's virtual columns
                "sha256": {k: str(ds.attrs["sha256"]) for k, ds in s["views"].items() if "sha256" in ds.attrs}}


def write_main(f: h5py.File, shards: list[dict[str, Any]], offsets: np.ndarray, folder: str) -> None:
    """Fill an empty main file ``f``: virtual datasets over ``shards`` (manifest entries, in order),
    the global cloud offsets (V + 1,) and the manifest attribute. ``folder``: the shard folder's
    name, relative to the main file."""
    n = sum(s["rows"] for s in shards)
    n_points = sum(s["points"] for s in shards)
    if len(offsets) != n + 1 or int(offsets[-1]) != n_points:
        raise ValueError(f"offsets for {len(offsets) - 1} views / {int(offsets[-1])} points, shards hold "
                         f"{n} / {n_points}")
    views = f.create_group("views")
    for col, (tail, dtype, fill) in VIEW_COLUMNS.items():
        _virtual(views, col, f"views/{col}", tail, dtype, fill, shards, "rows", folder)
    descs = f.create_group("descriptors")
    widths: dict[str, int] = {}
    for s in shards:
        for k, w in s["descriptors"].items():
            widths.setdefault(k, w)
    for k, w in widths.items():
        _virtual(descs, k, f"descriptors/{k}", (w,), np.float32, np.nan,
                 [s if k in s["descriptors"] else {**s, "skip": True} for s in shards], "rows", folder)
    clouds = f.create_group("clouds")
    _virtual(clouds, "points", "clouds/points", (3,), np.float32, None, shards, "points", folder)
    if any(s["normals"] for s in shards):
        _virtual(clouds, "normals", "clouds/normals", (3,), np.float32, np.nan,
                 [s if s["normals"] else {**s, "skip": True} for s in shards], "points", folder)
    clouds.create_dataset("offsets", data=np.asarray(offsets, np.int64))
    f.attrs["shards"] = json.dumps(shards, sort_keys=True)


def _virtual(group: h5py.Group, name: str, source: str, tail: tuple[int, ...], dtype: Any, fill: Any,
             shards: list[dict[str, Any]], count: str, folder: str) -> None:
    total = sum(s[count] for s in shards)
    layout = h5py.VirtualLayout(shape=(total, *tail), dtype=dtype)
    start = 0
    for s in shards:
        rows = s[count]
        if rows and not s.get("skip"):
            layout[start:start + rows] = h5py.VirtualSource(f"{folder}/{s['file']}", source,
                                                            shape=(rows, *tail))
        start += rows
    group.create_virtual_dataset(name, layout, fillvalue=fill)


def missing_shards(main: Path, shards: list[dict[str, Any]]) -> list[str]:
    """Listed shard files that are not there (a virtual dataset would read them as fill values)."""
    folder = shard_dir(main)
    return [s["file"] for s in shards if not (folder / s["file"]).is_file()]


def remove_unlisted(main: Path, keep: list[dict[str, Any]] | None) -> None:
    """Delete the shard files (and dead writers' temp files) that the manifest ``keep`` does not list.
    Call under the write lock."""
    folder = shard_dir(main)
    if not folder.is_dir():
        return
    listed = {s["file"] for s in keep or []}
    for p in folder.iterdir():
        if p.name not in listed:
            with contextlib.suppress(OSError):
                p.unlink()
    if not listed:
        with contextlib.suppress(OSError):
            folder.rmdir()


def link_or_copy(src: Path, dst: Path) -> None:
    """``dst`` holds ``src``'s bytes: a hard link (instant) where the filesystem allows one."""
    try:
        os.link(src, dst)
    except OSError:
        import shutil

        shutil.copyfile(src, dst)
