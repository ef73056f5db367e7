"""Write aside, then rename: the one way kinrec replaces a file, so a reader never sees half of one.

The new content goes to ``<name>.tmp-<pid>`` in the target's own folder (``os.replace`` is atomic
only within one filesystem), is flushed to disk, and is renamed over the target; the folder is
then flushed so the rename itself survives a crash. A writer that fails or is killed leaves the
old file intact; its temp file is removed on failure, or by ``remove_stale_temps`` after a kill.
"""

from __future__ import annotations

import contextlib
import glob
import os
import re
from collections.abc import Iterator
from pathlib import Path

__all__ = ["fsync_dir", "fsync_path", "remove_stale_temps", "replacing", "temp_path", "write_bytes"]


def temp_path(path: str | os.PathLike[str]) -> Path:
    """The temp file this process writes ``path`` through: ``<name>.tmp-<pid>`` beside it."""
    path = Path(path)
    return path.with_name(f"{path.name}.tmp-{os.getpid()}")


def fsync_path(path: str | os.PathLike[str]) -> None:
    """Flush a file's content (or a folder's entries) to disk; ``OSError`` when that fails."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_dir(directory: str | os.PathLike[str]) -> None:
    """Flush a folder's entries (a rename into it) to disk; a no-op where that is not possible."""
    with contextlib.suppress(OSError):  # not every filesystem lets a directory be fsync'ed
        fsync_path(directory)


@contextlib.contextmanager
def replacing(path: str | os.PathLike[str], *, durable: bool = True) -> Iterator[Path]:
    """Yield the temp path to write ``path``'s new content to; on leaving, rename it over ``path``.

    Parameters
    ----------
    path : path-like
        The file to create or replace (through a symlink, resolve it first to keep the link).
    durable : bool
        fsync the temp file before the rename and the folder after it, so the new file survives a
        power loss (model databases). False keeps only the atomicity, for streams of many files
        (captured frames) where a flush per file would cost frames.

    Yields
    ------
    Path
        ``temp_path(path)``; the caller creates and closes it.

    Raises
    ------
    Whatever the body or the rename raises (``OSError``...), after removing the temp file.
    """
    path = Path(path)
    tmp = temp_path(path)
    try:
        yield tmp
        if durable:
            fsync_path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    if durable:
        fsync_dir(path.parent)


def write_bytes(path: str | os.PathLike[str], data: bytes, *, durable: bool = True) -> None:
    """Replace ``path`` with ``data`` atomically (``replacing``). Raises ``OSError``."""
    with replacing(path, durable=durable) as tmp:
        tmp.write_bytes(data)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def remove_stale_temps(path: str | os.PathLike[str], *, own: bool = True) -> None:
    """Remove ``path``'s temp files left by writers that died (pid gone) or (``own``) by this process.

    With ``own`` call it under the caller's write lock; ``own=False`` (only dead writers' files) is
    safe anywhere, e.g. when a reader opens the file: a temp file of a live process is its writer's.
    """
    path = Path(path)
    prefix = path.name + ".tmp-"
    for p in path.parent.glob(glob.escape(prefix) + "*"):
        m = re.fullmatch(r"\d+", p.name[len(prefix):])
        if m is None:
            continue
        pid = int(m.group(0))
        if (own and pid == os.getpid()) or (pid != os.getpid() and not _pid_alive(pid)):
            with contextlib.suppress(OSError):
                p.unlink()
