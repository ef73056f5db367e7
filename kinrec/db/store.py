"""The model database: one HDF5 file (h5py) holding every training view of every object.

File layout (schema 1)::

    /                       attrs: format="kinrec-model-db", schema_version=1, created, modified,
                                   kinrec_version, next_view_id
    /views/view_id          (V,)      int64    stable id, never reused (returned by ``append``)
    /views/name             (V,)      utf-8    instance name, e.g. coke_can_1
    /views/category         (V,)      utf-8    geometric class, e.g. soda_can
    /views/color            (V,)      utf-8    colour class, e.g. cola ("" if not given)
    /views/source           (V,)      utf-8    file the view came from
    /views/time             (V,)      utf-8    ISO-8601 UTC, when trained
    /views/meta             (V,)      utf-8    JSON object of free key/values
    /views/centroid         (V, 3)    float64
    /views/size             (V, 3)    float64  oriented size [width, depth, height] (m)
    /views/n_points         (V,)      int64    points of the full-resolution view
    /views/pose             (V, 4, 4) float64  NaN where unknown
    /views/has_normals      (V,)      bool
    /descriptors/<key>      (V, D)    float32  one dataset per descriptor; NaN rows where a view
                                               lacks that descriptor (key added after it was trained)
    /clouds/points          (N, 3)    float32  every view's cloud voxelised to 5 mm, concatenated
    /clouds/normals         (N, 3)    float32  (only once some view has normals; NaN where none)
    /clouds/offsets         (V + 1,)  int64    view i = points[offsets[i]:offsets[i + 1]]
    /stats                  attrs: json = the calibration dict (``set_stats`` / ``stats``)

Every dataset is chunked and resizable along its first axis, so ``append`` only extends them: the
existing rows are neither rewritten nor recomputed (adding an object must not retrain the others).
A new descriptor key is a new dataset under ``/descriptors``; readers take whatever keys are there,
so it needs no schema bump.

Writes are atomic (``kinrec.io.atomic``): the file is read into memory (HDF5's ``core`` driver),
modified there, written to ``<path>.tmp-<pid>`` in the same directory, fsync'ed and renamed over the
original with ``os.replace``. A writer killed midway leaves the old file intact; its temp file is
removed by the next open once its writer is gone. A full disk is one ``DatabaseError`` and leaves the
old file. One writer at a time (``kinrec.db.lock``): a write holds an exclusive ``flock`` on
``.<name>.lock`` beside the file (removed when the write ends), so two processes appending at once
both land, one after the other; a writer waits up to a minute for another before giving up with an
error. Whether the file exists is decided under the lock too (``write_views``: two writers creating
one database both land). Readers take no lock: they see the file as it was before or after a write,
never during one. Opening checks the structure, and checksums (Fletcher32 on numeric datasets, a
SHA-256 per text column, HDF5's own on metadata) report silent damage. The text export
(``export_text``) is ``kinrec.db.export``.

Streamed writes (``StagedViews``, ``ModelDB.write_staged``; what ``kinrec train`` does): the views
are written in batches, as they are described, to ``NAME.stage.tmp-<pid>`` beside the database (a
complete schema-1 file), and under the lock that file is renamed in as the new database, or as the
next shard of an append (copied into a database that stays one small file), after the calibration
has run on old + new views; memory does not grow with the views. ``load`` leaves the clouds of a
large database in the file (``kinrec.db.clouds``): read per view, for the few candidates
recognition aligns and verifies.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import shutil
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import IO, Any

import h5py
import numpy as np

from kinrec.db import export, lock, shards
from kinrec.db.clouds import CloudPart, LazyClouds, identity, open_same_file
from kinrec.db.views import DESCRIPTOR_SIZES, ModelViews, ViewRecord
from kinrec.errors import DatabaseError
from kinrec.io import atomic

FORMAT = "kinrec-model-db"
SCHEMA_VERSION = 2  # 2: the rows may live in shard files (kinrec.db.shards); 1 is read as ever
# A database file this large grows by shard files instead of copy-and-rename (kinrec.db.shards):
# copying 64 MiB (~3,000 views with clouds) takes ~0.1-0.3 s, beyond it the copy dominates an append.
SHARD_ABOVE_BYTES = 64 * 2**20
# ``load`` leaves the clouds on disk (read per candidate, ``kinrec.db.clouds``) above this many bytes
# of points and normals (~5,000 views of 600 points with normals): below it one read of the whole
# datasets is faster than a read per candidate, and recognition memory is small either way.
LAZY_CLOUDS_ABOVE_BYTES = 64 * 2**20
# Views a streamed write (``StagedViews``) buffers before writing them to its staging file, and the
# bytes of arrays (a real view with SIFT and ORB rows is ~0.25 MB: 64 of them).
STAGE_BATCH = 256
STAGE_BATCH_BYTES = 16 * 2**20

_STR = h5py.string_dtype("utf-8")
# What h5py/numpy raise on a file whose structure is damaged (datasets of the wrong kind or shape).
_CORRUPT = (OSError, KeyError, ValueError, TypeError, RuntimeError, IndexError, AttributeError)
_TEXT_COLUMNS = ("name", "category", "color", "source", "time", "meta")
# Every /views column: row shape after the first axis and kind ("str", or a numpy dtype kind).
_COLUMNS: dict[str, tuple[tuple[int, ...], str]] = {
    "view_id": ((), "i"), **{c: ((), "str") for c in _TEXT_COLUMNS}, "centroid": ((3,), "f"),
    "size": ((3,), "f"), "n_points": ((), "i"), "pose": ((4, 4), "f"), "has_normals": ((), "b")}
_ROW_CHUNK = 256          # views per chunk of the per-view datasets
_POINT_CHUNK = 4096       # points per chunk of /clouds/* (48 KiB)


def _descriptor_chunk(width: int) -> int:
    """Rows per chunk of a (V, width) float32 dataset: about 64 KiB, so small databases stay small."""
    return max(1, min(_ROW_CHUNK, 2**14 // width))


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def _kinrec_version() -> str:
    from kinrec import __version__

    return __version__


def _resizable(group: h5py.Group, name: str, tail: tuple[int, ...], dtype: Any, chunk: int,
               fill: Any = None) -> h5py.Dataset:
    # Fletcher32 checksums every chunk, so HDF5 refuses to read a flipped bit; HDF5 cannot filter
    # variable-length strings: those carry a content hash instead (``_seal_text``).
    checksum = h5py.check_string_dtype(np.dtype(dtype)) is None
    return group.create_dataset(name, shape=(0, *tail), maxshape=(None, *tail), dtype=dtype,
                                chunks=(chunk, *tail), fillvalue=fill, fletcher32=checksum)


def _text_digest(ds: h5py.Dataset) -> str:
    """SHA-256 of a string dataset's values (each utf-8, NUL-terminated), for ``sha256`` attributes."""
    return _values_digest(ds[()])


def _values_digest(values: Any) -> str:
    """SHA-256 of stored string values (bytes, as h5py reads them), as ``_text_digest``."""
    values = list(values)
    if not values:
        return hashlib.sha256().hexdigest()
    # The stored bytes are the UTF-8 values: hash them joined in one call (a Python loop per row
    # made every open of a 250,000-view database take a second per column).
    return hashlib.sha256(b"\0".join(values) + b"\0").hexdigest()


def _seal_text(f: h5py.File) -> None:
    """Store the content hash of every text column (checked on open by ``_check_structure``)."""
    for col in _TEXT_COLUMNS:
        if col in f["views"]:
            f[f"views/{col}"].attrs["sha256"] = _text_digest(f[f"views/{col}"])


def _extend(ds: h5py.Dataset, values: np.ndarray) -> None:
    """Append rows to a resizable dataset (the rows already there are not touched)."""
    n = ds.shape[0]
    if len(values) == 0:
        return
    ds.resize(n + len(values), axis=0)
    ds[n:] = values


def _init_layout(f: h5py.File, created: str | None = None) -> None:
    f.attrs["format"] = FORMAT
    f.attrs["schema_version"] = np.int64(SCHEMA_VERSION)
    f.attrs["created"] = created or _now()
    f.attrs["modified"] = f.attrs["created"]
    f.attrs["kinrec_version"] = _kinrec_version()
    f.attrs["next_view_id"] = np.int64(0)
    views = f.create_group("views")
    _resizable(views, "view_id", (), np.int64, _ROW_CHUNK)
    for col in _TEXT_COLUMNS:
        _resizable(views, col, (), _STR, _ROW_CHUNK)
    _resizable(views, "centroid", (3,), np.float64, _ROW_CHUNK)
    _resizable(views, "size", (3,), np.float64, _ROW_CHUNK)
    _resizable(views, "n_points", (), np.int64, _ROW_CHUNK)
    _resizable(views, "pose", (4, 4), np.float64, _ROW_CHUNK, fill=np.nan)
    _resizable(views, "has_normals", (), np.bool_, _ROW_CHUNK)
    f.create_group("descriptors")
    clouds = f.create_group("clouds")
    _resizable(clouds, "points", (3,), np.float32, _POINT_CHUNK)
    offsets = _resizable(clouds, "offsets", (), np.int64, _ROW_CHUNK)
    _extend(offsets, np.zeros(1, np.int64))
    stats = f.create_group("stats")
    stats.attrs["json"] = "{}"


def _check_record(r: ViewRecord, i: int) -> None:
    """Shapes and types of one record; a ValueError here is a bug in the caller, not user input."""
    where = f"record {i} ({r.source or r.name!r})"
    if not isinstance(r.name, str) or not r.name:
        raise ValueError(f"{where}: name must be a non-empty string")
    for attr in ("category", "color", "source", "time"):
        if not isinstance(getattr(r, attr), str):
            raise ValueError(f"{where}: {attr} must be a string")
    cloud = np.asarray(r.cloud)
    if cloud.ndim != 2 or cloud.shape[1] != 3:
        raise ValueError(f"{where}: cloud must be (M, 3), got {cloud.shape}")
    if r.cloud_normals is not None and np.shape(r.cloud_normals) != cloud.shape:
        raise ValueError(f"{where}: cloud_normals must match cloud {cloud.shape}, "
                         f"got {np.shape(r.cloud_normals)}")
    if np.shape(r.centroid) != (3,) or np.shape(r.size) != (3,):
        raise ValueError(f"{where}: centroid and size must be (3,)")
    if r.pose is not None and np.shape(r.pose) != (4, 4):
        raise ValueError(f"{where}: pose must be (4, 4), got {np.shape(r.pose)}")
    if not all(isinstance(k, str) for k in r.meta):
        raise ValueError(f"{where}: meta keys must be strings")
    for key, value in r.descriptors.items():
        if not re.fullmatch(r"[A-Za-z0-9_.-]+", key):
            raise ValueError(f"{where}: descriptor key {key!r} is not a plain name")
        shape = np.shape(value)
        if len(shape) != 1:
            raise ValueError(f"{where}: descriptor {key} must be 1-D, got {shape}")
        if key in DESCRIPTOR_SIZES and shape[0] != DESCRIPTOR_SIZES[key]:
            raise ValueError(f"{where}: descriptor {key} has {shape[0]} values, "
                             f"expected {DESCRIPTOR_SIZES[key]}")


@dataclass(frozen=True)
class WriteResult:
    """What ``ModelDB.write_views`` did: the database, the new views' ids, how many views it holds
    now, how many an ``overwrite`` replaced (-1: a damaged file) and the stats stored."""

    db: ModelDB
    view_ids: list[int]
    n_views: int
    replaced: int
    stats: dict[str, Any]


def _make_parent(path: Path) -> None:
    """Create the folder a new database goes in (one line naming ``path`` when that fails)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DatabaseError(f"cannot create its directory: {exc.strerror or exc}", path) from None


class ModelDB:
    """A model database file. Opening checks that it is a kinrec database this version can read.

    Nothing is held open between calls: every read opens the file, every write goes through an
    atomic copy-modify-rename (see the module docstring), so readers never see a half-written file.
    (A ``load`` with its clouds left on disk keeps its files open for the ``ModelViews``' lifetime,
    so it keeps reading the version it loaded.)

    Raises
    ------
    DatabaseError
        missing, not HDF5, truncated/corrupt, foreign HDF5, or a newer schema.
    """

    _lock_depth = 0  # > 0 while this object holds the write lock (writes nest inside remove)

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        with self._open_read():
            pass
        _remove_stale_writes(self._target(), own=False)

    # -- opening -----------------------------------------------------------------------------

    @classmethod
    def create(cls, path: str | os.PathLike[str], overwrite: bool = False) -> ModelDB:
        """Create an empty database (atomically; parent directories are made).

        Raises
        ------
        DatabaseError
            the file exists and ``overwrite`` is False, or it exists and is not a kinrec
            database (an empty file counts as none) or has a newer schema, or it cannot be written.
        """
        path = Path(path)
        if path.is_dir():
            raise DatabaseError("is a directory", path)
        if path.exists() and not overwrite:
            raise DatabaseError("already exists (remove it, or create with overwrite)", path)
        _make_parent(path)
        db = cls.__new__(cls)
        db.path = path
        with db._write_lock():
            if path.exists():
                # `--db scene.pcd` and the like, or a newer kinrec's database: overwrite only
                # replaces a model database this kinrec can write (a damaged one included).
                db._replaceable_views(path)
            with db._writing(copy=False) as f:
                _init_layout(f)
            shards.remove_unlisted(db._target(), None)  # an overwritten database's shards
        return db

    @classmethod
    def write_views(cls, path: str | os.PathLike[str], records: list[ViewRecord], *, mode: str = "append",
                    stats: dict[str, Any] | Callable[[ModelViews], dict[str, Any]] | None = None) -> WriteResult:
        """Store training views at ``path`` in one atomic write, deciding what is there under the lock.

        Args:
            records: the views to add.
            mode: ``append`` (create the database if there is none, else add to it), ``new`` (create
                it; an existing one is an error) or ``overwrite`` (replace an existing kinrec database,
                of this schema or older, by one holding only ``records``).
            stats: the calibration to store with them: a dict, or a function of the views stored
                after the write (old and new), called under the lock, so the thresholds cover exactly
                what is stored, whatever other writers added meanwhile.

        Whether the file exists is decided inside the lock: two processes creating one database at
        once both land (the second appends to the first's). Raises ``DatabaseError`` for a newer
        schema, a foreign or corrupt file (``append``), an existing one (``new``), or a write error.
        """
        records = list(records)
        for i, r in enumerate(records):
            _check_record(r, i)
        db = cls._for_writing(path, mode)
        with db._write_lock():
            exists, replaced = db._decide(mode)
            copy = exists and mode == "append"
            if copy and records and db._sharded_or_large():
                # a large database grows by a shard (nothing stored is rewritten), still in the lock
                ids, n_views, stored = db._append_shard(records, stats)
                return WriteResult(db=db, view_ids=ids, n_views=n_views, replaced=0, stats=stored)
            with db._writing(copy=copy) as f:
                if not copy:
                    _init_layout(f)
                ids = db._append_into(f, records) if records else []
                n_views, stored = _store_stats(f, stats)
            if not copy:
                shards.remove_unlisted(db._target(), None)  # an overwritten database's shards
        return WriteResult(db=db, view_ids=ids, n_views=n_views, replaced=replaced, stats=stored)

    @classmethod
    def write_staged(cls, staged: StagedViews, *, mode: str = "append",
                     stats: dict[str, Any] | Callable[[ModelViews], dict[str, Any]] | None = None) -> WriteResult:
        """``write_views`` for streamed views (``StagedViews``): the same database, view for view,
        without holding the views in memory. Under the lock, ``new``/``overwrite`` (or an append
        with no database there yet) renames the staged file in as the database; an append adds it
        as a new shard, or copies its rows into a database that stays one file below
        ``SHARD_ABOVE_BYTES`` (as ``write_views`` does). ``staged`` is used up either way."""
        db = cls._for_writing(staged.db_path, mode)
        with staged, db._write_lock():
            exists, replaced = db._decide(mode)
            target = db._target()
            if exists and mode == "append":
                if staged.n_views and (db._sharded_or_large()
                                       or target.stat().st_size + staged.nbytes() >= SHARD_ABOVE_BYTES):
                    ids, n_views, stored = db._commit_shard(staged, stats)
                    return WriteResult(db=db, view_ids=ids, n_views=n_views, replaced=0, stats=stored)
                with db._writing(copy=True) as f:
                    db._check_labels(f, staged.labels())
                    ids = _extend_columns(f, staged.columns())
                    n_views, stored = _store_stats(f, stats)
                return WriteResult(db=db, view_ids=ids, n_views=n_views, replaced=replaced, stats=stored)
            _remove_stale_writes(target)
            text = None if stats is None or callable(stats) else _stats_json(stats)
            ids, stored_json = staged.finish(target, first_id=0, stats=stats if callable(stats) else text)
            shards.remove_unlisted(target, None)  # an overwritten database's shards
        return WriteResult(db=db, view_ids=ids, n_views=len(ids), replaced=replaced,
                           stats=json.loads(stored_json))

    @classmethod
    def _for_writing(cls, path: str | os.PathLike[str], mode: str) -> ModelDB:
        """A ``ModelDB`` for a write in ``mode`` to ``path`` (its folder made), not opened yet."""
        if mode not in ("append", "new", "overwrite"):
            raise ValueError(f"mode must be append, new or overwrite, not {mode!r}")
        path = Path(path)
        if path.is_dir():
            raise DatabaseError("is a directory", path)
        _make_parent(path)
        db = cls.__new__(cls)
        db.path = path
        return db

    def _decide(self, mode: str) -> tuple[bool, int]:
        """Under the write lock: whether a database is there, and how many views an ``overwrite``
        replaces (-1: a damaged file); refuses ``new`` onto an existing one."""
        target = self._target()
        exists = target.exists() and target.stat().st_size > 0
        if exists and mode == "new":
            raise DatabaseError("already exists (use --append to add to it, or --overwrite to replace it)",
                                self.path)
        return exists, self._replaceable_views(target) if exists and mode == "overwrite" else 0

    def _replaceable_views(self, target: Path) -> int:
        """The number of views of the database ``overwrite`` replaces (-1: unreadable); refuses a
        foreign file or a newer schema, which no writing command may replace."""
        if not _is_kinrec_file(target):
            raise DatabaseError("exists and is not a kinrec model database; not overwriting it "
                                "(delete it first if it should go)", self.path)
        try:
            with h5py.File(target, "r") as f:
                version = int(f.attrs.get("schema_version", 0))
                n = int(f["views/view_id"].shape[0])
        except _CORRUPT:
            return -1  # a damaged database may be replaced
        if version > SCHEMA_VERSION:
            raise DatabaseError(f"schema version {version} is newer than this kinrec writes "
                                f"({SCHEMA_VERSION}); not replacing it (upgrade kinrec)", self.path)
        return n

    @classmethod
    def open_or_create(cls, path: str | os.PathLike[str]) -> ModelDB:
        """The database at ``path``, created empty if there is no file there yet (for ``train``)."""
        return cls(path) if Path(path).exists() else cls.create(path)

    @contextlib.contextmanager
    def _open_read(self, verify_text: bool = True) -> Iterator[h5py.File]:
        """The file, opened for reading after the header and structure checks. ``verify_text``
        False: leave out re-hashing the stored text columns (an append, which neither reads nor
        rewrites them, right after ``ModelDB(path)`` checked them)."""
        path = self.path
        if not path.exists():
            raise DatabaseError("no such model database (create one with `kinrec train`)", path)
        if path.is_dir():
            raise DatabaseError("is a directory, not a model database", path)
        try:
            is_hdf5 = h5py.is_hdf5(str(path))
        except OSError as exc:
            raise DatabaseError(f"cannot read: {exc}", path) from None
        if not is_hdf5:
            raise DatabaseError("not an HDF5 file, so not a kinrec model database", path)
        try:
            f = h5py.File(path, "r")
        except OSError as exc:
            raise DatabaseError(f"cannot open as HDF5, truncated or corrupt ({_short(exc)})", path) from None
        try:
            self._check_header(f, verify_text)
            yield f
        except _CORRUPT as exc:
            raise DatabaseError(f"corrupt model database ({_short(exc)})", path) from None
        finally:
            f.close()

    def _check_header(self, f: h5py.File, verify_text: bool = True) -> None:
        fmt = f.attrs.get("format")
        if isinstance(fmt, bytes):
            fmt = fmt.decode("utf-8", "replace")
        if fmt != FORMAT:
            raise DatabaseError("an HDF5 file but not a kinrec model database (no format="
                                f"{FORMAT!r} attribute)", self.path)
        try:
            version = int(f.attrs["schema_version"])
        except (KeyError, TypeError, ValueError):
            raise DatabaseError("kinrec model database without a valid schema_version", self.path) from None
        if version > SCHEMA_VERSION:
            raise DatabaseError(f"schema version {version} is newer than this kinrec reads "
                                f"({SCHEMA_VERSION}); upgrade kinrec", self.path)
        if version < 1:
            raise DatabaseError(f"invalid schema version {version}", self.path)
        missing = [g for g in ("views", "descriptors", "clouds", "stats") if g not in f]
        if missing:
            raise DatabaseError(f"corrupt model database (missing groups {missing})", self.path)
        listed = shards.manifest(f)
        if listed is not None:  # before reading through the virtual datasets into the shards
            gone = shards.missing_shards(self._target(), listed)
            if gone:
                raise DatabaseError(f"corrupt model database (shard files missing from "
                                    f"{shards.shard_dir(self._target()).name}/: {gone[:3]})", self.path)
        self._check_structure(f, listed, verify_text)
        n = f["views/view_id"].shape[0]
        lengths = {f"views/{k}": f[f"views/{k}"].shape[0] for k in f["views"]}
        lengths.update({f"descriptors/{k}": f[f"descriptors/{k}"].shape[0] for k in f["descriptors"]})
        bad = sorted(k for k, v in lengths.items() if v != n)
        if bad or f["clouds/offsets"].shape[0] != n + 1:
            raise DatabaseError(f"corrupt model database (row counts differ: {bad or 'clouds/offsets'})",
                                self.path)
        offsets = f["clouds/offsets"][()]
        n_points = f["clouds/points"].shape[0]
        normals_ok = "normals" not in f["clouds"] or f["clouds/normals"].shape == (n_points, 3)
        if (offsets[0] != 0 or offsets[-1] != n_points or np.any(np.diff(offsets) < 0) or not normals_ok
                or f["clouds/points"].shape[1:] != (3,)):
            raise DatabaseError("corrupt model database (cloud offsets do not match the points)", self.path)
        flat = [k for k, ds in f["descriptors"].items() if ds.ndim != 2]
        if flat:
            raise DatabaseError(f"corrupt model database (descriptors {flat} are not 2-D)", self.path)

    def _check_structure(self, f: h5py.File, listed: list[dict[str, Any]] | None = None,
                         verify_text: bool = True) -> None:
        """Every dataset and attribute a reader needs, of the right kind and shape, and the text
        checksums (of each shard's rows, for a sharded file): a damaged file is reported when
        opened, not as a crash (or silently) later."""
        def corrupt(problem: str) -> DatabaseError:
            return DatabaseError(f"corrupt model database ({problem})", self.path)

        views = f["views"]
        for col, (tail, kind) in _COLUMNS.items():
            ds = views.get(col)
            if not isinstance(ds, h5py.Dataset):
                raise corrupt(f"no dataset /views/{col}")
            is_text = h5py.check_string_dtype(ds.dtype) is not None
            if (kind == "str") != is_text or (not is_text and ds.dtype.kind not in {"i": "iu"}.get(kind, kind)) \
                    or ds.shape[1:] != tail:
                raise corrupt(f"/views/{col} is {ds.dtype} {ds.shape}, not the {kind} column it should be")
        for key, ds in f["descriptors"].items():
            if not isinstance(ds, h5py.Dataset) or ds.ndim != 2 or ds.dtype.kind != "f":
                raise corrupt(f"/descriptors/{key} is not a 2-D float dataset")
            if key in DESCRIPTOR_SIZES and ds.shape[1] != DESCRIPTOR_SIZES[key]:
                raise corrupt(f"/descriptors/{key} has {ds.shape[1]} values per view, {key} has "
                              f"{DESCRIPTOR_SIZES[key]}")
        try:
            next_id = int(f.attrs["next_view_id"])
        except (KeyError, TypeError, ValueError):
            raise corrupt("no valid next_view_id attribute") from None
        ids = views["view_id"][()]
        # Writers keep ids ascending (the cheap test); any other order must still be free of repeats.
        if len(ids) and (int(ids.max()) >= next_id or not (
                bool(np.all(ids[1:] > ids[:-1])) or len(np.unique(ids)) == len(ids))):
            raise corrupt("view ids are repeated or not below next_view_id")
        try:
            stats = json.loads(str(f["stats"].attrs.get("json", "{}")))
        except ValueError:
            raise corrupt("/stats is not valid JSON") from None
        if not isinstance(stats, dict):
            raise corrupt(f"/stats holds a JSON {type(stats).__name__}, not an object")
        if not verify_text:
            return
        verified = set()
        for col in _TEXT_COLUMNS:
            if listed is not None:  # virtual columns: each shard's rows against the shard's own hash
                digests = [e.get("sha256", {}).get(col) for e in listed]
                if all(digests):
                    values, start = views[col][()], 0
                    for e, digest in zip(listed, digests):
                        if _values_digest(values[start:start + e["rows"]]) != digest:
                            raise corrupt(f"/views/{col} of shard {e['file']} does not match its "
                                          "checksum: the file is damaged")
                        start += e["rows"]
                    verified.add(col)
                continue
            stored = views[col].attrs.get("sha256")
            if stored is not None:
                if str(stored) != _text_digest(views[col]):
                    raise corrupt(f"/views/{col} does not match its checksum: the file is damaged")
                verified.add(col)
        if "meta" in verified:
            return  # exactly what a writer stored (each row json.dumps of a dict): no need to parse it again
        for i, text in enumerate(views["meta"].asstr()[()].tolist()):
            try:
                ok = isinstance(json.loads(text), dict)
            except ValueError:
                ok = False
            if not ok:
                raise corrupt(f"metadata of view {int(ids[i])} is not a JSON object: {text[:40]!r}")

    # -- atomic writing ----------------------------------------------------------------------

    def _target(self) -> Path:
        """The file a write replaces: through a symlink, the real file (the link stays a link)."""
        return self.path.resolve() if self.path.is_symlink() else self.path

    @contextlib.contextmanager
    def _write_lock(self) -> Iterator[None]:
        """Hold the exclusive write lock (``kinrec.db.lock``); re-entrant within one ``ModelDB``."""
        if self._lock_depth:
            self._lock_depth += 1
            try:
                yield
            finally:
                self._lock_depth -= 1
            return
        with lock.write_lock(self._target(), owner=self.path):
            self._lock_depth = 1
            try:
                yield
            finally:
                self._lock_depth = 0

    @contextlib.contextmanager
    def _writing(self, copy: bool = True) -> Iterator[h5py.File]:
        """Under the write lock, yield the database (or a new empty one) in memory, then write it
        beside the file, fsync it and rename it over.

        HDF5 works on an in-memory image (the ``core`` driver, nothing written back); only Python
        writes the disk. A full disk or a failing device is then one ``OSError`` from ``write``,
        never an HDF5 I/O error inside ``close`` (which left h5py's objects half-freed: exit 139).
        """
        with self._write_lock():
            if copy:
                with self._open_read():  # the file may have changed since it was opened
                    pass
            target = self._target()
            _remove_stale_writes(target)
            try:
                # libver "latest": checksummed metadata (object headers, attributes), HDF5 >= 1.10.
                # No HDF5 file lock: the file is only read into memory (readers may hold it open).
                f = h5py.File(target if copy else atomic.temp_path(target), "r+" if copy else "w",
                              driver="core", backing_store=False, libver="latest", locking=False)
            except OSError as exc:
                raise DatabaseError(f"cannot open for writing: {_short(exc)}", self.path) from None
            try:
                try:
                    yield f
                    f.attrs["modified"] = _now()
                    _seal_text(f)
                    f.flush()
                    image = f.id.get_file_image()
                finally:
                    f.close()
                with atomic.replacing(target) as tmp:
                    with open(tmp, "wb") as out:
                        out.write(image)
                    if copy:
                        shutil.copymode(target, tmp)
            except DatabaseError:
                raise
            except OSError as exc:
                raise DatabaseError(f"cannot write: {exc.strerror or _short(exc)}", self.path) from None

    # -- writing -----------------------------------------------------------------------------

    def append(self, records: list[ViewRecord], stats: dict[str, Any] | None = None) -> list[int]:
        """Add training views; returns their view ids (stable, never reused).

        ``stats``: also replace the calibration figures, in the same atomic write (so an interrupted
        ``train`` never leaves views without the thresholds calibrated on them).

        Existing rows are not touched: every dataset is extended. A descriptor key the file does not
        have yet gets a new dataset, NaN for the views already stored; a stored key a record lacks
        is NaN in that record's row.

        Raises
        ------
        ValueError
            a malformed record (wrong shapes; a caller bug).
        DatabaseError
            an object already stored with another category or colour, or a write error.
        """
        records = list(records)
        for i, r in enumerate(records):
            _check_record(r, i)
        if not records and stats is None:
            return []
        text = None if stats is None else _stats_json(stats)
        with self._write_lock():
            if records and self._sharded_or_large():
                return self._append_shard(records, stats)[0]
            with self._writing() as f:  # a small database stays one file: copy, append, rename
                ids = self._append_into(f, records) if records else []
                if text is not None:
                    f["stats"].attrs["json"] = text
                return ids

    def _sharded_or_large(self) -> bool:
        """Whether an append goes to a shard: the database is sharded already, or so large that
        copying it per append would cost more than ``SHARD_ABOVE_BYTES`` of writing."""
        with self._open_read(verify_text=False) as f:
            sharded = shards.manifest(f) is not None
        return sharded or self._target().stat().st_size >= SHARD_ABOVE_BYTES

    def _append_shard(self, records: list[ViewRecord],
                      stats: dict[str, Any] | Callable[[ModelViews], dict[str, Any]] | None = None
                      ) -> tuple[list[int], int, dict[str, Any]]:
        """The batch as a new shard, then the main file replaced (``kinrec.db.shards``), under the
        write lock: a writer killed before the rename leaves the old database (its unlisted shard is
        removed by the next write). ``stats``: as in ``write_views`` (a function sees old + new
        views). Returns the new view ids, the number of views stored and the stats stored."""
        with self._write_lock(), StagedViews(self._target()) as staged:
            staged.add_many(records)
            return self._commit_shard(staged, stats)

    def _commit_shard(self, staged: StagedViews,
                      stats: dict[str, Any] | Callable[[ModelViews], dict[str, Any]] | None
                      ) -> tuple[list[int], int, dict[str, Any]]:
        """``staged`` (closed afterwards) renamed in as the database's next shard, then the main file
        replaced; under the write lock. Returns what ``_append_shard`` does."""
        target = self._target()
        stats_json = stats if stats is None or callable(stats) else _stats_json(stats)
        with self._write_lock(), self._open_read(verify_text=False) as f:
            listed = shards.manifest(f)
            self._check_labels(f, staged.labels())
            widths = {k: int(ds.shape[1]) for k, ds in f["descriptors"].items()}
            next_id = int(f.attrs["next_view_id"])
            n_rows = int(f["views/view_id"].shape[0])
            offsets = f["clouds/offsets"][()]
            attrs = {k: f.attrs[k] for k in ("created", "kinrec_version")}
            if not isinstance(stats_json, str):
                stats_json = str(f["stats"].attrs.get("json", "{}"))
        for k, width in staged.widths().items():
            if k in widths and width != widths[k]:
                raise ValueError(f"descriptor {k} has {width} values, the database stores {widths[k]}")
        folder = shards.shard_dir(target)
        try:
            _remove_stale_writes(target)
            shards.remove_unlisted(target, listed)  # shards of killed writers, or replaced by remove
            folder.mkdir(exist_ok=True)
            entries = list(listed or [])
            if listed is None and n_rows:
                # A file holding its rows inline becomes the first shard, by a hard link (no copy).
                first = f"{0:012d}-inline.h5"
                with contextlib.suppress(FileNotFoundError):
                    (folder / first).unlink()
                shards.link_or_copy(target, folder / first)
                entries.append(shards.entry_of(folder / first, first))
            name = f"{next_id:012d}.h5"
            counts = staged.counts()
            ids, _ = staged.finish(folder / name, first_id=next_id, created=str(attrs["created"]))
            entries.append(shards.entry_of(folder / name, name))
            new_offsets = np.concatenate([offsets, offsets[-1] + np.cumsum(counts)])
            with atomic.replacing(target) as tmp:
                with h5py.File(tmp, "w") as g:
                    g.attrs["format"] = FORMAT
                    g.attrs["schema_version"] = np.int64(SCHEMA_VERSION)
                    g.attrs["created"] = attrs["created"]
                    g.attrs["modified"] = _now()
                    g.attrs["kinrec_version"] = _kinrec_version()
                    g.attrs["next_view_id"] = np.int64(next_id + len(ids))
                    shards.write_main(g, entries, new_offsets, folder.name)
                    g.create_group("stats").attrs["json"] = stats_json
                    if callable(stats):  # calibrated on what the new version stores, before it is renamed in
                        g.flush()
                        stats_json = _stats_json(stats(_views_in(g, clouds="borrow")))
                        g["stats"].attrs["json"] = stats_json
                shutil.copymode(target, tmp)
        except OSError as exc:
            raise DatabaseError(f"cannot write: {_short(exc)}", self.path) from None
        return ids, n_rows + len(ids), json.loads(stats_json)

    def _append_into(self, f: h5py.File, records: list[ViewRecord]) -> list[int]:
        """Add ``records`` to the open file ``f`` (labels checked against the stored ones)."""
        self._check_labels(f, _labels_of(records))
        return _extend_columns(f, _columns_of(records))

    def _check_labels(self, f: h5py.File, labels: Iterable[tuple[str, str, str, str]]) -> None:
        """One object, one category and colour: refuse a view that contradicts the stored ones.
        ``labels``: (name, category, color, source) per new view (``_labels_of``)."""
        known: dict[str, tuple[str, str]] = {}
        if f["views/name"].shape[0]:
            # Each object's first row (what every later row must agree with), without a Python loop
            # over the stored rows: a big database has few objects and many views.
            names = f["views/name"][()].tolist()
            first = dict(zip(reversed(names), range(len(names) - 1, -1, -1)))  # name -> its first row
            rows = sorted(first.values())
            cats, cols = f["views/category"][rows], f["views/color"][rows]
            for row, c, k in zip(rows, cats, cols):
                known[names[row].decode()] = (c.decode(), k.decode())
        for name, category, color, source in labels:
            label = known.setdefault(name, (category, color))
            if label != (category, color):
                raise DatabaseError(
                    f"object {name!r} is stored as category {label[0]!r} colour {label[1]!r}; "
                    f"a view ({source or 'no source'}) says {category!r} {color!r} — remove the "
                    "object first to relabel it", self.path)

    def remove(self, name: str) -> int:
        """Remove every view of object ``name``; returns how many were removed (0: nothing written).

        The file is rebuilt from the remaining rows (HDF5 does not give back space of shrunk
        datasets), keeping their view ids, times and the database's stats and created date. A
        descriptor no remaining view has is dropped.
        """
        with self._write_lock():  # read and rewrite as one: no append may land in between
            n = self._remove(name)
            if n:
                shards.remove_unlisted(self._target(), None)  # the rows are inline again
            return n

    def _remove(self, name: str) -> int:
        with self._open_read() as f:
            names = f["views/name"].asstr()[()]
            keep = names != name
            n_removed = int((~keep).sum())
            if n_removed == 0:
                return 0
            raw = _read_raw(f)
            created = str(f.attrs.get("created", _now()))
            next_id = int(f.attrs["next_view_id"])
            stats_json = str(f["stats"].attrs.get("json", "{}"))
        idx = np.flatnonzero(keep)
        with self._writing(copy=False) as g:
            _init_layout(g, created=created)
            g.attrs["next_view_id"] = np.int64(next_id)
            g["stats"].attrs["json"] = stats_json
            views = g["views"]
            for col, values in raw["views"].items():
                _extend(views[col], values[idx])
            for k, values in raw["descriptors"].items():
                values = values[idx]
                if np.isnan(values).all():
                    continue  # no remaining view has this descriptor: drop the key
                width = values.shape[1]
                ds = _resizable(g["descriptors"], k, (width,), np.float32,
                                _descriptor_chunk(width), fill=np.nan)
                _extend(ds, values)
            offsets = raw["offsets"]
            counts = (offsets[1:] - offsets[:-1])[idx]
            spans = [np.arange(offsets[i], offsets[i + 1]) for i in idx]
            take = np.concatenate(spans) if spans else np.zeros(0, np.int64)
            _extend(g["clouds/offsets"], np.cumsum(counts).astype(np.int64))
            _extend(g["clouds/points"], raw["points"][take])
            if raw["normals"] is not None and raw["views"]["has_normals"][idx].any():
                ds = _resizable(g["clouds"], "normals", (3,), np.float32, _POINT_CHUNK, fill=np.nan)
                _extend(ds, raw["normals"][take])
        return n_removed

    def set_stats(self, stats: dict[str, Any]) -> None:
        """Store the calibration figures (JSON-able: numbers, strings, nested dicts and lists).

        E.g. ``{"accept": 40.0, "reject": 200.0, "unknown": 63.9, "lovo_mean": {"coke_can_1": 21.3}}``.
        Replaces what was stored. Floats round-trip exactly.
        """
        text = _stats_json(stats)
        with self._writing() as f:
            f["stats"].attrs["json"] = text

    # -- reading -----------------------------------------------------------------------------

    @property
    def stats(self) -> dict[str, Any]:
        """The calibration dict stored by ``set_stats`` ({} if none)."""
        with self._open_read() as f:
            return json.loads(str(f["stats"].attrs.get("json", "{}")))

    def load(self, descriptors: Iterable[str] | None = None, clouds: str = "auto") -> ModelViews:
        """Every view as arrays (what the recognisers search).

        descriptors: read only these keys (a pipeline's ``Method.descriptors``; keys the database
        lacks are left out); None reads every key.
        clouds: ``memory`` reads the clouds into memory too; ``lazy`` leaves them in the file, read
        per view when asked for (``ModelViews.cloud``, ``kinrec.db.clouds``: the loaded version stays
        readable whatever writers do meanwhile); ``auto``: lazy above ``LAZY_CLOUDS_ABOVE_BYTES``.
        """
        if clouds not in ("auto", "memory", "lazy"):
            raise ValueError(f"clouds must be auto, memory or lazy, not {clouds!r}")
        with self._open_read() as f:
            if clouds == "auto":
                n_points = int(f["clouds/points"].shape[0])
                size = 12 * n_points * (2 if "normals" in f["clouds"] else 1)
                clouds = "lazy" if size > LAZY_CLOUDS_ABOVE_BYTES else "memory"
            return _views_in(f, None if descriptors is None else tuple(descriptors), clouds,
                             self._target())

    def views_of(self, name: str) -> list[ViewRecord]:
        """The stored views of object ``name`` as records ([] if there is none)."""
        with self._open_read() as f:
            names = f["views/name"].asstr()[()]
            idx = np.flatnonzero(names == name)
            if len(idx) == 0:
                return []
            sel = idx.tolist()
            cols = {c: f[f"views/{c}"].asstr()[sel] for c in _TEXT_COLUMNS}
            num = {c: f[f"views/{c}"][sel] for c in ("centroid", "size", "n_points", "pose", "has_normals")}
            descs = {k: ds[sel] for k, ds in f["descriptors"].items()}
            offsets = f["clouds/offsets"][()]
            has_normals_ds = "normals" in f["clouds"]
            records = []
            for j, i in enumerate(idx):
                lo, hi = int(offsets[i]), int(offsets[i + 1])
                pose = num["pose"][j]
                records.append(ViewRecord(
                    name=str(cols["name"][j]), category=str(cols["category"][j]),
                    color=str(cols["color"][j]),
                    descriptors={k: d[j] for k, d in descs.items() if not np.isnan(d[j]).all()},
                    cloud=f["clouds/points"][lo:hi],
                    centroid=num["centroid"][j], size=num["size"][j], n_points=int(num["n_points"][j]),
                    cloud_normals=(f["clouds/normals"][lo:hi]
                                   if has_normals_ds and num["has_normals"][j] else None),
                    pose=None if np.isnan(pose).all() else pose,
                    source=str(cols["source"][j]), time=str(cols["time"][j]),
                    meta=json.loads(cols["meta"][j]),
                ))
            return records

    def list_objects(self) -> list[tuple[str, str, str, int]]:
        """(name, category, color, n_views) per object, in the order objects were first added."""
        with self._open_read() as f:
            names = f["views/name"].asstr()[()]
            cats = f["views/category"].asstr()[()]
            cols = f["views/color"].asstr()[()]
        objects: dict[str, list] = {}
        for n, c, k in zip(names, cats, cols):
            entry = objects.setdefault(str(n), [str(n), str(c), str(k), 0])
            entry[3] += 1
        return [tuple(e) for e in objects.values()]  # type: ignore[misc]

    def info(self) -> dict[str, Any]:
        """Summary: path, format, schema, counts, descriptors (key -> length), dates, size on disk."""
        with self._open_read() as f:
            names = f["views/name"].asstr()[()]
            out = {
                "path": str(self.path),
                "format": FORMAT,
                "schema_version": int(f.attrs["schema_version"]),
                "kinrec_version": str(f.attrs.get("kinrec_version", "")),
                "n_views": int(len(names)),
                "n_objects": int(len(set(names.tolist()))),
                "n_cloud_points": int(f["clouds/points"].shape[0]),
                "normals": bool(np.any(f["views/has_normals"][()])),
                "descriptors": {k: int(ds.shape[1]) for k, ds in f["descriptors"].items()},
                "created": str(f.attrs.get("created", "")),
                "modified": str(f.attrs.get("modified", "")),
                "stats": sorted(json.loads(str(f["stats"].attrs.get("json", "{}")))),
            }
            listed = shards.manifest(f)
        folder = shards.shard_dir(self._target())
        out["size_bytes"] = self.path.stat().st_size + sum(
            (folder / s["file"]).stat().st_size for s in (listed or []))
        out["shards"] = len(listed or [])
        return out

    def export_text(self, out: str | os.PathLike[str] | IO[str]) -> None:
        """Write a human-readable dump (a path, or an open text stream such as sys.stdout).

        Like the ``.mdl`` model files of the RoboCup thesis: a header, then one block per view with
        its name, labels, metainfo, geometry and every descriptor value (shortest exact text).
        """
        info = self.info()
        stats = self.stats
        with self._open_read() as f:
            raw = _read_raw(f)
        export.export_text(out, info, stats, raw)

    def __repr__(self) -> str:
        return f"ModelDB({str(self.path)!r})"


def _is_kinrec_file(path: Path) -> bool:
    """Whether ``path`` is empty or an HDF5 file with kinrec's format attribute (of any schema)."""
    try:
        if path.stat().st_size == 0:
            return True
        with h5py.File(path, "r") as f:
            fmt = f.attrs.get("format")
    except OSError:
        return False
    return (fmt.decode("utf-8", "replace") if isinstance(fmt, bytes) else fmt) == FORMAT


def _stats_json(stats: dict[str, Any]) -> str:
    try:
        return json.dumps(stats, sort_keys=True, allow_nan=True, default=_json_default)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"stats must be JSON-able: {exc}") from None


def _short(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:200] or type(exc).__name__


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"{type(obj).__name__} is not JSON-able")


def _labels_of(records: Iterable[ViewRecord]) -> list[tuple[str, str, str, str]]:
    """(name, category, color, source) of each record, what ``_check_labels`` compares."""
    return [(r.name, r.category, r.color, r.source) for r in records]


def _columns_of(records: list[ViewRecord]) -> dict[str, Any]:
    """Records as the column blocks ``_extend_columns`` appends (the layout of ``_read_raw``):
    ``views`` column -> (n, ...) array (no ``view_id``: ids are given when the rows are stored),
    ``descriptors`` key -> (n, D) float32 (NaN rows for records lacking the key), ``counts`` (n,)
    int64 points per view, ``points`` (sum counts, 3) float32, ``normals`` the same or None."""
    now = _now()
    keys = list(dict.fromkeys(k for r in records for k in r.descriptors))
    width_of = {k: next(len(r.descriptors[k]) for r in records if k in r.descriptors) for k in keys}
    descriptors = {}
    for k, width in width_of.items():
        block = np.full((len(records), width), np.nan, np.float32)
        for i, r in enumerate(records):
            if k in r.descriptors:
                value = np.asarray(r.descriptors[k], np.float32)
                if len(value) != width:
                    raise ValueError(f"record {i} ({r.source or r.name!r}): descriptor {k} has "
                                     f"{len(value)} values, the database stores {width}")
                block[i] = value
        descriptors[k] = block
    poses = np.full((len(records), 4, 4), np.nan)
    for i, r in enumerate(records):
        if r.pose is not None:
            poses[i] = r.pose
    has_normals = np.array([r.cloud_normals is not None for r in records], np.bool_)
    counts = np.array([len(r.cloud) for r in records], np.int64)
    points = (np.concatenate([np.asarray(r.cloud, np.float32) for r in records])
              if counts.sum() else np.zeros((0, 3), np.float32))
    normals = None
    if has_normals.any():
        normals = np.full((int(counts.sum()), 3), np.nan, np.float32)
        start = 0
        for r, c in zip(records, counts):
            if r.cloud_normals is not None:
                normals[start:start + c] = np.asarray(r.cloud_normals, np.float32)
            start += c
    views = {
        "name": [r.name for r in records], "category": [r.category for r in records],
        "color": [r.color for r in records], "source": [r.source for r in records],
        "time": [r.time or now for r in records],
        "meta": [json.dumps({str(k): v for k, v in r.meta.items()}, sort_keys=True, ensure_ascii=False,
                            default=str) for r in records],
        "centroid": np.array([r.centroid for r in records], np.float64).reshape(-1, 3),
        "size": np.array([r.size for r in records], np.float64).reshape(-1, 3),
        "n_points": np.array([r.n_points for r in records], np.int64),
        "pose": poses, "has_normals": has_normals,
    }
    return {"views": views, "descriptors": descriptors, "counts": counts, "points": points,
            "normals": normals}


def _extend_columns(f: h5py.File, columns: dict[str, Any]) -> list[int]:
    """Append column blocks (``_columns_of``, or ``_read_raw`` of another file: its ``view_id`` is
    ignored) to the open database ``f``, giving the rows the next view ids; returns them.

    A descriptor key ``f`` lacks gets a new dataset, NaN for the views stored before; a stored key
    the blocks lack is NaN for the new rows (the dataset's fill value)."""
    views, descs, clouds = f["views"], f["descriptors"], f["clouds"]
    n_old = views["view_id"].shape[0]
    cols = columns["views"]
    n_new = len(cols["name"])
    if n_new == 0:
        return []
    for k, block in columns["descriptors"].items():
        if k in descs and block.shape[1] != descs[k].shape[1]:
            raise ValueError(f"descriptor {k} has {block.shape[1]} values, the database stores "
                             f"{descs[k].shape[1]}")
    first_id = int(f.attrs["next_view_id"])
    ids = list(range(first_id, first_id + n_new))
    _extend(views["view_id"], np.array(ids, np.int64))
    for col in _TEXT_COLUMNS:
        _extend(views[col], np.array(list(cols[col]), dtype=object))
    for col in ("centroid", "size", "n_points", "pose", "has_normals"):
        _extend(views[col], np.asarray(cols[col]))
    for k in descs:
        if k not in columns["descriptors"]:
            descs[k].resize(n_old + n_new, axis=0)  # NaN rows (the fill value)
    for k, block in columns["descriptors"].items():
        if k not in descs:
            ds = _resizable(descs, k, (block.shape[1],), np.float32, _descriptor_chunk(block.shape[1]),
                            fill=np.nan)
            ds.resize(n_old, axis=0)  # NaN rows (the fill value) for views stored before the key
        _extend(descs[k], block)
    # Clouds: ragged, appended after the last stored point.
    points = clouds["points"]
    n_pts_old = points.shape[0]
    counts = np.asarray(columns["counts"], np.int64)
    _extend(clouds["offsets"], n_pts_old + np.cumsum(counts))
    _extend(points, columns["points"])
    normals = columns["normals"]
    if normals is not None or "normals" in clouds:
        if "normals" not in clouds:
            normals_ds = _resizable(clouds, "normals", (3,), np.float32, _POINT_CHUNK, fill=np.nan)
            normals_ds.resize(n_pts_old, axis=0)
        if normals is None:
            clouds["normals"].resize(n_pts_old + int(counts.sum()), axis=0)  # NaN: no normals
        else:
            _extend(clouds["normals"], normals)
    f.attrs["next_view_id"] = np.int64(first_id + n_new)
    return ids



def _remove_stale_writes(target: Path, own: bool = True) -> None:
    """Remove what killed writers left beside ``target``: full copies' temporaries (``own``: this
    process's too, under the write lock; False on open) and streamed writes' staging files (dead
    writers' only: a live one's is its own)."""
    atomic.remove_stale_temps(target, own=own)
    atomic.remove_stale_temps(stage_base(target), own=False)


def _store_stats(f: h5py.File, stats: dict[str, Any] | Callable[[ModelViews], dict[str, Any]] | None
                 ) -> tuple[int, dict[str, Any]]:
    """Store ``stats`` (a dict, or a function of the views ``f`` holds now) in the open database ``f``
    (None: keep what is there); returns its view count and the stats it holds."""
    if stats is not None:
        value = stats(_views_in(f, clouds="borrow")) if callable(stats) else stats
        f["stats"].attrs["json"] = _stats_json(value)
    return int(f["views/view_id"].shape[0]), json.loads(str(f["stats"].attrs["json"]))


def _views_in(f: h5py.File, keys: tuple[str, ...] | None = None, clouds: str = "memory",
              path: Path | None = None) -> ModelViews:
    """Every view of an open database file as ``ModelViews``; ``keys``: only these descriptors.

    clouds: ``memory`` reads every cloud into the arrays; ``borrow`` reads them on demand through
    ``f`` (valid while ``f`` is open: a stats callback); ``lazy`` on demand through files of its own,
    opened now (``kinrec.db.clouds``; ``path``: the database file ``f`` is)."""
    raw = _read_raw(f, keys, clouds=clouds == "memory", descriptors=clouds != "borrow")
    if clouds == "borrow":  # a stats callback reads the keys it calibrates on, not every one
        raw["descriptors"] = DescriptorsOnDemand(f["descriptors"], keys)
    stats = json.loads(str(f["stats"].attrs.get("json", "{}")))
    v = raw["views"]
    has_normals = "normals" in f["clouds"] and bool(np.all(v["has_normals"]))
    normals = raw["normals"] if has_normals else None  # ModelViews holds normals for all views or none
    lazy = None
    if clouds == "borrow":
        part = CloudPart(path=Path(f.filename), identity=(0, 0), first=0, rows=len(v["name"]),
                         point_base=0)
        lazy = LazyClouds.of_parts([part], [f], raw["offsets"], has_normals, borrowed=True)
    elif clouds == "lazy":
        assert path is not None
        lazy = _open_clouds(f, path, raw["offsets"], has_normals)
    elif clouds != "memory":
        raise ValueError(f"clouds must be memory, borrow or lazy, not {clouds!r}")
    return ModelViews(
        names=v["name"], categories=v["category"], colors=v["color"], sources=v["source"],
        descriptors=raw["descriptors"], centroids=v["centroid"], sizes=v["size"],
        n_points=v["n_points"], cloud_points=raw["points"], cloud_offsets=raw["offsets"],
        cloud_normals=normals, poses=v["pose"], stats=stats, view_ids=v["view_id"], lazy_clouds=lazy,
    )


def _open_clouds(f: h5py.File, path: Path, offsets: np.ndarray, has_normals: bool) -> LazyClouds:
    """``LazyClouds`` over the files of the open database ``f`` at ``path``: ``f``'s own file
    re-opened (the same inode, through its descriptor) when it holds its rows, else each shard."""
    listed = shards.manifest(f)
    handles: list[h5py.File] = []
    parts: list[CloudPart] = []
    fds: list[int | None] = []
    try:
        if listed is None:
            # this very file, whatever a writer renames over ``path`` meanwhile: a descriptor of it
            # kept for the clouds' lifetime (a forked worker re-opens the file from it)
            fd = os.dup(f.id.get_vfd_handle())
            fds.append(fd)
            handles.append(open_same_file(fd, path))
            parts.append(CloudPart(path=path, identity=identity(os.fstat(fd)), first=0,
                                   rows=int(f["views/view_id"].shape[0]), point_base=0))
        else:
            folder = shards.shard_dir(path)
            first = 0
            for e in listed:
                h = h5py.File(folder / e["file"], "r")
                handles.append(h)
                fds.append(None)
                if h["views/view_id"].shape[0] != e["rows"]:
                    raise DatabaseError("changed while it was being loaded; load it again", path)
                parts.append(CloudPart(path=folder / e["file"], identity=identity(os.fstat(h.id.get_vfd_handle())),
                                       first=first, rows=int(e["rows"]), point_base=int(offsets[first])))
                first += int(e["rows"])
    except (OSError, DatabaseError) as exc:
        for h in handles:
            h.close()
        for fd in fds:
            if fd is not None:
                os.close(fd)
        if isinstance(exc, DatabaseError):
            raise
        raise DatabaseError(f"cannot open for its clouds ({_short(exc)}); load it again", path) from None
    return LazyClouds.of_parts(parts, handles, offsets, has_normals, fds=fds)


class DescriptorsOnDemand(Mapping):
    """Key -> (V, D) float32 descriptors of an open file, each read when first asked for (then kept):
    what a stats callback gets, so that calibration reads the keys it uses (``vfh``, ...) and not the
    large ones nothing calibrates on (``sift``, ``orb``: ~0.2 MB a view). Valid while the file is open."""

    def __init__(self, group: h5py.Group, keys: tuple[str, ...] | None = None) -> None:
        self._group = group
        self._keys = [k for k in group if keys is None or k in keys]
        self._read: dict[str, np.ndarray] = {}

    def __getitem__(self, key: str) -> np.ndarray:
        if key not in self._keys:
            raise KeyError(key)
        if key not in self._read:
            self._read[key] = self._group[key][()]
        return self._read[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)

    def complete(self, key: str) -> bool:
        """Whether every view has ``key`` (no all-NaN row). A key of at most ~16 MB is read whole and
        kept (calibration reads it next); a larger one (``sift``, ``orb``) in blocks of ~16 MB, not kept."""
        ds = self._group[key]
        step = max(1, 2**24 // (4 * max(1, ds.shape[1])))
        if ds.shape[0] <= step:
            return not np.isnan(self[key]).all(axis=1).any()
        return not any(np.isnan(ds[lo:lo + step]).all(axis=1).any() for lo in range(0, ds.shape[0], step))


def _read_raw(f: h5py.File, keys: tuple[str, ...] | None = None, clouds: bool = True,
              descriptors: bool = True) -> dict[str, Any]:
    """Every dataset into memory (one read per dataset: what makes ``load`` fast); ``keys``: only
    these descriptors; ``clouds`` False: not the points and normals (None), only the offsets;
    ``descriptors`` False: no descriptor ({})."""
    views: dict[str, np.ndarray] = {}
    for col in f["views"]:
        ds = f[f"views/{col}"]
        if h5py.check_string_dtype(ds.dtype) is not None:
            views[col] = np.array(ds.asstr()[()].tolist(), dtype=str).reshape(-1)
        else:
            views[col] = ds[()]
    return {
        "views": views,
        "descriptors": {k: ds[()] for k, ds in f["descriptors"].items()
                        if descriptors and (keys is None or k in keys)},
        "points": f["clouds/points"][()] if clouds else None,
        "normals": f["clouds/normals"][()] if clouds and "normals" in f["clouds"] else None,
        "offsets": f["clouds/offsets"][()],
    }


def stage_path(target: Path) -> Path:
    """The staging file of a streamed write to ``target`` by this process: ``NAME.stage.tmp-<pid>``
    beside it (``atomic.remove_stale_temps(stage_base(target))`` removes a killed writer's)."""
    return atomic.temp_path(stage_base(target))


def stage_base(target: Path) -> Path:
    """What staging files are named after (``stage_path``): ``NAME.stage`` beside ``target``."""
    return target.with_name(target.name + ".stage")


def _record_bytes(r: ViewRecord) -> int:
    """Bytes of a record's arrays (descriptors, cloud, normals): what its buffering costs."""
    return (sum(np.asarray(v).nbytes for v in r.descriptors.values()) + np.asarray(r.cloud).nbytes
            + (0 if r.cloud_normals is None else np.asarray(r.cloud_normals).nbytes))


class StagedViews:
    """A streamed write: views written to a staging file beside the database as they come, in
    batches of ``batch`` (or ``STAGE_BATCH_BYTES``), so that neither their clouds nor their
    descriptors stay in memory; the staged file becomes the database (``ModelDB.write_staged``: a
    new or overwritten database, or one new shard of an append) in one atomic rename.

    The staging file is a complete schema-1 database (``NAME.stage.tmp-<pid>``, see ``stage_path``);
    its view ids are given when it is committed. Leaving the ``with`` block without committing, or
    ``discard``, deletes it; after a kill, the next writer or reader of the database removes it.
    What stays in memory: each object's labels (name -> category, colour: a contradiction is an
    error as soon as it is added) and up to ``batch`` records (fewer when they hold more than
    ``STAGE_BATCH_BYTES`` of arrays).
    """

    def __init__(self, path: str | os.PathLike[str], batch: int = STAGE_BATCH) -> None:
        self.db_path = Path(path)
        target = self.db_path.resolve() if self.db_path.is_symlink() else self.db_path
        _make_parent(target)
        self.path = stage_path(target)
        self._batch = batch
        self._buffer: list[ViewRecord] = []
        self._buffered_bytes = 0
        self._labels: dict[str, tuple[str, str, str]] = {}  # name -> (category, color, first source)
        self.n_views = 0
        try:
            # libver "latest", as every database file (checksummed metadata)
            self._file: h5py.File | None = h5py.File(self.path, "w", libver="latest", locking=False)
            _init_layout(self._file)
        except OSError as exc:
            raise DatabaseError(f"cannot write its staging file {self.path.name}: {_short(exc)}",
                                self.db_path) from None

    def __enter__(self) -> StagedViews:
        return self

    def __exit__(self, *exc: object) -> None:
        self.discard()

    def add(self, record: ViewRecord) -> None:
        """Stage one view (shapes checked: ValueError; a label contradicting an earlier view of the
        same object: DatabaseError)."""
        _check_record(record, self.n_views)
        first = self._labels.setdefault(record.name, (record.category, record.color, record.source))
        if first[:2] != (record.category, record.color):
            raise DatabaseError(
                f"object {record.name!r} is labelled category {first[0]!r} colour {first[1]!r} by "
                f"{first[2] or 'one view'} and {record.category!r} {record.color!r} by "
                f"{record.source or 'another'}", self.db_path)
        self._buffer.append(record)
        self._buffered_bytes += _record_bytes(record)
        self.n_views += 1
        if len(self._buffer) >= self._batch or self._buffered_bytes >= STAGE_BATCH_BYTES:
            self.flush()

    def add_many(self, records: Iterable[ViewRecord]) -> None:
        for r in records:
            self.add(r)

    def flush(self) -> None:
        """Write the buffered views to the staging file."""
        if not self._buffer:
            return
        f = self._open()
        try:
            _extend_columns(f, _columns_of(self._buffer))
        except OSError as exc:
            raise DatabaseError(f"cannot write its staging file: {_short(exc)}", self.db_path) from None
        self._buffer, self._buffered_bytes = [], 0

    def _open(self) -> h5py.File:
        if self._file is None:
            raise RuntimeError("the staged views were committed or discarded")
        return self._file

    def labels(self) -> list[tuple[str, str, str, str]]:
        """(name, category, color, source) of each staged object (for ``_check_labels``)."""
        return [(n, c, k, s) for n, (c, k, s) in self._labels.items()]

    def widths(self) -> dict[str, int]:
        """Descriptor key -> values per view, of the staged views."""
        self.flush()
        return {k: int(ds.shape[1]) for k, ds in self._open()["descriptors"].items()}

    def counts(self) -> np.ndarray:
        """(n_views,) int64 cloud points per staged view."""
        self.flush()
        return np.diff(self._open()["clouds/offsets"][()])

    def nbytes(self) -> int:
        """Size of the staging file so far."""
        self.flush()
        self._open().flush()
        return self.path.stat().st_size

    def columns(self) -> dict[str, Any]:
        """Every staged row as the column blocks ``_extend_columns`` appends (read into memory:
        for appending to a small database)."""
        self.flush()
        raw = _read_raw(self._open())
        normals = raw["normals"] if bool(np.any(raw["views"]["has_normals"])) else None
        return {"views": raw["views"], "descriptors": raw["descriptors"],
                "counts": np.diff(raw["offsets"]), "points": raw["points"], "normals": normals}

    def finish(self, dest: Path, first_id: int, created: str | None = None,
               stats: Callable[[ModelViews], dict[str, Any]] | str | None = None) -> tuple[list[int], str]:
        """Number the staged views from ``first_id``, store ``stats`` (JSON text, or a function of
        the staged views, called before the rename), seal the file and rename it to ``dest``
        atomically (fsync'ed). Returns the view ids and the stats JSON stored; the staged views are
        gone afterwards."""
        self.flush()
        f = self._open()
        try:
            n = int(f["views/view_id"].shape[0])
            ids = list(range(first_id, first_id + n))
            if n:
                f["views/view_id"][:] = np.arange(first_id, first_id + n, dtype=np.int64)
            f.attrs["next_view_id"] = np.int64(first_id + n)
            if created is not None:
                f.attrs["created"] = created
            if callable(stats):
                f.flush()
                stats = _stats_json(stats(_views_in(f, clouds="borrow")))
            if stats is not None:
                f["stats"].attrs["json"] = stats
            text = str(f["stats"].attrs["json"])
            f.attrs["modified"] = _now()
            _seal_text(f)
            f.close()
            self._file = None
            with atomic.replacing(dest) as tmp:
                os.replace(self.path, tmp)
        except OSError as exc:
            raise DatabaseError(f"cannot write: {exc.strerror or _short(exc)}", self.db_path) from None
        return ids, text

    def discard(self) -> None:
        """Delete the staging file (nothing of it reaches the database)."""
        if self._file is not None:
            with contextlib.suppress(Exception):
                self._file.close()
            self._file = None
        with contextlib.suppress(OSError):
            self.path.unlink()
