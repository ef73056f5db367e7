"""Clouds read on demand: recognition of a large database without its stored clouds in memory.

Recognition needs a view's 5 mm cloud (and normals) only for the few candidates kNN returns (ICP and
hypothesis verification), while a database of 10^5 views holds ~10^8 cloud points (1-2 GiB).
``ModelDB.load`` therefore gives large databases a ``LazyClouds`` instead of the arrays: each view's
cloud is read from the file when asked for, and the last ``cache_views`` are kept (an LRU cache: a
scene's objects ask for the same candidates again in verification).

Consistency with writers: ``LazyClouds`` keeps its files open from the moment the database was
loaded, so a writer that atomically replaces the database (``os.replace``) or deletes shards
(``remove``) does not change what it reads: the open handles keep the old inodes. A sharded database
is read from its shard files directly, not through the main file's virtual datasets (HDF5 reads a
virtual dataset's missing source file as fill values, silently). h5py handles are not shared across
``fork``: a forked worker (``--jobs``) re-opens the same inodes through ``/proc/self/fd`` (inherited
descriptors); a process that received the object pickled (a Dask worker) opens the paths and checks
they are still the files that were loaded (device and inode), else ``DatabaseError``.
"""

from __future__ import annotations

import contextlib
import os
import threading
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from kinrec.errors import DatabaseError

CACHE_VIEWS = 256  # views whose clouds stay in memory: more than one scene's candidates


@dataclass(frozen=True)
class CloudPart:
    """One file holding the clouds of the global views ``first .. first + rows - 1``.

    path: the file (the main file, or one shard); identity: (st_dev, st_ino) when it was loaded;
    point_base: global point offset of its first view (its own ``/clouds/points`` start at 0)."""

    path: Path
    identity: tuple[int, int]
    first: int
    rows: int
    point_base: int


def identity(st: os.stat_result) -> tuple[int, int]:
    """(st_dev, st_ino): which file a path or descriptor is, whatever its name now."""
    return (st.st_dev, st.st_ino)


class _OpenParts:
    """The h5py handles of the parts, one set per process (re-opened after a fork or unpickling)."""

    def __init__(self, parts: list[CloudPart], handles: list[h5py.File] | None = None,
                 borrowed: bool = False, fds: list[int | None] | None = None) -> None:
        self.parts = parts
        self.borrowed = borrowed  # handles owned by the caller (valid while it keeps them open)
        self._pid = os.getpid()
        self._handles: list[h5py.File | None] = list(handles) if handles else [None] * len(parts)
        # a descriptor of each part's file (its handle's, or ``fds``): what a forked child re-opens
        self._fds: list[int | None] = [
            (fds[i] if fds is not None and fds[i] is not None else _vfd(h)) for i, h in enumerate(self._handles)]
        self._owned = [fd for fd in fds or [] if fd is not None]  # closed with this object
        self._lock = threading.Lock()

    def handle(self, p: int) -> h5py.File:
        with self._lock:
            if os.getpid() != self._pid:
                self._after_fork()
            h = self._handles[p]
            if h is None:
                h = self._handles[p] = self._reopen(p)
            return h

    def _after_fork(self) -> None:
        """In a forked child: keep each inherited file's inode by a duplicated descriptor, close
        the parent's h5py handles here (HDF5 would otherwise reuse their state for the same inode),
        and re-open from the duplicates on first use."""
        self._pid = os.getpid()
        fds: list[int | None] = []
        for h, fd in zip(self._handles, self._fds):
            kept = None
            if fd is not None:
                try:
                    kept = os.dup(fd)
                except OSError:
                    kept = None
            if h is not None and not self.borrowed:
                h.close()
            fds.append(kept)
        self._fds, self._handles = fds, [None] * len(self.parts)
        self._owned = [fd for fd in fds if fd is not None]

    def _reopen(self, p: int) -> h5py.File:
        part, fd = self.parts[p], self._fds[p]
        if fd is not None:
            with contextlib.suppress(OSError):
                if identity(os.fstat(fd)) == part.identity:  # the very file that was loaded
                    return open_same_file(fd, part.path)
        gone = DatabaseError("was replaced or removed after the database was loaded; load it again",
                             part.path)
        if not part.path.is_file():
            raise gone
        try:
            h = h5py.File(part.path, "r")
        except OSError as exc:
            raise DatabaseError(f"cannot re-open for its clouds: {exc}", part.path) from None
        fd = _vfd(h)
        if fd is None or identity(os.fstat(fd)) != part.identity:
            h.close()
            raise gone
        return h

    def __getstate__(self) -> dict[str, Any]:
        if self.borrowed:
            raise TypeError("clouds borrowed from an open file cannot leave this process")
        return {"parts": self.parts}  # a descriptor means nothing in another process

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["parts"])  # type: ignore[misc]  # handles open on first use

    def close(self) -> None:
        if self.borrowed or os.getpid() != self._pid:
            return
        for h in self._handles:
            if h is not None:
                h.close()
        self._handles = [None] * len(self.parts)

    def __del__(self) -> None:
        for fd in getattr(self, "_owned", ()):
            with contextlib.suppress(OSError):
                os.close(fd)


def open_same_file(fd: int, path: Path) -> h5py.File:
    """The file open as descriptor ``fd`` (named ``path``), opened again for reading with an offset
    of its own: on Linux through ``/proc/self/fd`` (the same inode even when ``path`` has been
    replaced or deleted since; HDF5 cannot open a deleted file by name, so it reads through a Python
    file object), elsewhere by ``path`` checked to be the same inode. Raises ``OSError``."""
    proc = f"/proc/self/fd/{fd}"
    if os.path.exists(proc):
        return h5py.File(open(proc, "rb"), "r")  # noqa: SIM115 - h5py holds it open, closes it with the file
    h = h5py.File(path, "r")
    if identity(os.fstat(_vfd(h) or -1)) != identity(os.fstat(fd)):
        h.close()
        raise FileNotFoundError(f"{path} was replaced")
    return h


def _vfd(h: h5py.File | None) -> int | None:
    """The OS file descriptor of an open h5py file (default ``sec2`` driver), else None."""
    if h is None:
        return None
    try:
        fd = h.id.get_vfd_handle()
    except (ValueError, RuntimeError, TypeError):
        return None
    return fd if isinstance(fd, int) and fd >= 0 else None


class LazyClouds:
    """The clouds of a database's views, read from its file(s) on demand.

    ``points(i)`` / ``normals(i)``: view ``i``'s (M, 3) float32 cloud / normals (None when the
    database does not hold normals for every view), the last ``cache_views`` views cached.
    ``rows``: the stored view behind each view index (``subset``); None: the identity.
    """

    def __init__(self, files: _OpenParts, offsets: np.ndarray, has_normals: bool,
                 rows: np.ndarray | None = None, cache_views: int = CACHE_VIEWS) -> None:
        self._files = files
        self._offsets = np.asarray(offsets, np.int64)  # (V_stored + 1,) global
        self._firsts = np.array([p.first for p in files.parts], np.int64)
        self.has_normals = has_normals
        self._rows = rows
        self._cache_views = cache_views
        self._cache: OrderedDict[int, tuple[np.ndarray, np.ndarray | None]] = OrderedDict()
        self._lock = threading.Lock()
        self.reads = 0  # views read from disk (the cache's misses)

    @classmethod
    def of_parts(cls, parts: list[CloudPart], handles: list[h5py.File], offsets: np.ndarray,
                 has_normals: bool, *, borrowed: bool = False, fds: list[int | None] | None = None
                 ) -> LazyClouds:
        """Clouds of the files ``parts`` (open as ``handles``, in order of their first view;
        ``fds``: descriptors of those files where the handle has none of its own, kept open)."""
        return cls(_OpenParts(parts, handles, borrowed, fds), offsets, has_normals)

    def _stored_row(self, i: int) -> int:
        return int(i if self._rows is None else self._rows[i])

    def _read(self, row: int) -> tuple[np.ndarray, np.ndarray | None]:
        with self._lock:
            hit = self._cache.get(row)
            if hit is not None:
                self._cache.move_to_end(row)
                return hit
        p = int(np.searchsorted(self._firsts, row, side="right")) - 1
        part = self._files.parts[p]
        lo = int(self._offsets[row]) - part.point_base
        hi = int(self._offsets[row + 1]) - part.point_base
        f = self._files.handle(p)
        points = f["clouds/points"][lo:hi]
        normals = f["clouds/normals"][lo:hi] if self.has_normals else None
        with self._lock:
            self.reads += 1
            self._cache[row] = (points, normals)
            while len(self._cache) > self._cache_views:
                self._cache.popitem(last=False)
        return points, normals

    def points(self, i: int) -> np.ndarray:
        """(M, 3) float32 cloud of view ``i`` (a cached array: do not modify it)."""
        return self._read(self._stored_row(i))[0]

    def normals(self, i: int) -> np.ndarray | None:
        """(M, 3) float32 normals of view ``i``, or None when the database has none for some view."""
        return self._read(self._stored_row(i))[1] if self.has_normals else None

    def subset(self, idx: np.ndarray) -> LazyClouds:
        """The clouds of views ``idx`` (int array, in order), read from the same open files."""
        idx = np.asarray(idx, np.int64)
        rows = idx if self._rows is None else self._rows[idx]
        return LazyClouds(self._files, self._offsets, self.has_normals, rows, self._cache_views)

    def close(self) -> None:
        """Close the files this object opened (borrowed ones are the lender's)."""
        self._files.close()

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_cache"] = OrderedDict()
        del state["_lock"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._lock = threading.Lock()
