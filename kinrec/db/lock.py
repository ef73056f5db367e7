"""The model database's write lock: an exclusive ``flock`` on ``.<name>.lock`` beside the file.

One writer at a time, so two processes appending at once both land, one after the other (each
copy-modify-rename starts from the other's result). The lock file is removed before the lock is
released; a writer that locked a file since removed (or replaced) sees the path no longer names it
and tries again, so two writers never both hold the lock. Readers take no lock: writes replace
the file by a rename, so a reader sees it before or after a write, never during one.

Where there is no ``fcntl`` (Windows) there is no lock: one writer at a time is up to the user.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterator
from pathlib import Path

from kinrec.errors import DatabaseError

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = ["LOCK_WAIT", "lock_path", "write_lock"]

LOCK_WAIT = 60.0  # s a writer waits for another one before giving up
_POLL = 0.02      # s between attempts while another writer holds the lock


def lock_path(target: Path) -> Path:
    """The lock file of database file ``target``: ``.<name>.lock`` in the same folder."""
    return target.with_name(f".{target.name}.lock")


def _wait_busy(lock: Path) -> None:
    """One pause while another writer holds ``lock`` (a seam for tests that watch a writer wait)."""
    time.sleep(_POLL)


def _short(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:200] or type(exc).__name__


@contextlib.contextmanager
def write_lock(target: Path, *, wait: float | None = None, owner: Path | None = None) -> Iterator[None]:
    """Hold the exclusive write lock of database file ``target`` for the ``with`` body.

    Parameters
    ----------
    target : Path
        The database file (the real file, not a symlink to it).
    wait : float, optional
        Seconds to wait for another writer before giving up (default ``LOCK_WAIT``).
    owner : Path, optional
        The path errors name (the one the user gave); default ``target``.

    Raises
    ------
    DatabaseError
        The lock file cannot be created, or another writer held the lock for ``wait`` seconds.
    """
    owner = target if owner is None else owner
    if fcntl is None:  # pragma: no cover - Windows
        yield
        return
    lock = lock_path(target)
    deadline = time.monotonic() + (LOCK_WAIT if wait is None else wait)
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise DatabaseError(f"cannot create the write lock {lock.name}: {_short(exc)}", owner) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            if time.monotonic() >= deadline:
                raise DatabaseError(f"another process has been writing it for "
                                    f"{LOCK_WAIT if wait is None else wait:g} s (lock {lock.name}); "
                                    "try again later", owner) from None
            _wait_busy(lock)
            continue
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # locked a lock file its holder has just removed: take the new one
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            lock.unlink()
        os.close(fd)
