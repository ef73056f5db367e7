"""Reading a user's file whole or in part, with one-line errors (PCD files, camera files, configs).

One place decides what a missing file, a folder, a FIFO or device, an unreadable file and a file
over its size limit say, so every reader names the file and the problem the same way.
"""

from __future__ import annotations

import os
import stat

from kinrec.errors import InputError

__all__ = ["read_bytes"]


def read_bytes(path: str | os.PathLike[str], what: str, limit: int | None = None, *,
               head: bool = False, streams: bool = True) -> bytes:
    """The bytes of ``path``, a ``what`` ("PCD file", "camera file", ...).

    Parameters
    ----------
    limit
        Largest size read (bytes), ``None`` for no limit. The read is bounded whatever the file
        reports: a pipe (``--camera <(...)``) or a device reports size 0 and could be endless.
    head
        Return only the first ``limit`` bytes (a header); otherwise a file over ``limit`` is an error.
    streams
        Accept FIFOs and devices; ``False`` accepts regular files only (a binary reader that reads to
        the end would hang on a FIFO without a writer, or never end on ``/dev/zero``).

    Raises
    ------
    InputError
        naming ``path``: not found, a folder, not a regular file (``streams=False``), over ``limit``
        (``head=False``), or unreadable (permissions, a symlink loop, an I/O error).
    """
    try:
        mode = os.stat(path).st_mode
        if stat.S_ISDIR(mode):
            raise IsADirectoryError
        if not streams and not stat.S_ISREG(mode):
            raise InputError(f"not a regular file (a FIFO, device or socket); give a {what}", path)
        with open(path, "rb") as fp:
            raw = fp.read() if limit is None else fp.read(limit if head else limit + 1)
    except FileNotFoundError:
        raise InputError(f"{what} not found", path) from None
    except IsADirectoryError:
        raise InputError(f"is a folder, not a {what}", path) from None
    except OSError as exc:
        raise InputError(f"cannot read {what} ({exc.strerror or exc})", path) from None
    if not head and limit is not None and len(raw) > limit:
        raise InputError(f"is over {limit} bytes; that is too large for a {what}", path)
    return raw
