"""How RGB-D frames are read when the caller does not say: depth unit, camera, strictness.

The CLI's ``--depth-scale``, ``--intrinsics``, ``--camera`` and ``--strict`` set these once per run
(``use_read_options``); every ``load_frame`` then applies them, also in the training and evaluation
code that loads frames deep inside (and in its worker processes, which inherit them on fork).
Explicit ``load_frame`` arguments still win.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from kinrec.frame import Intrinsics

__all__ = ["ReadOptions", "current_read_options", "reading", "use_read_options"]


@dataclass(frozen=True)
class ReadOptions:
    """Defaults for reading RGB-D frames."""

    depth_scale: float | None = None
    """Metres per depth unit; None: the camera file's, else 0.001 (OpenNI millimetres)."""
    intrinsics: Intrinsics | None = None
    """Depth-camera intrinsics replacing any camera file's (``--intrinsics fx,fy,cx,cy``)."""
    camera: Path | None = None
    """A camera file to use for every frame instead of the one found beside it (``--camera``)."""
    strict: bool = False
    """A depth unit that looks wrong is an ``InputError`` rather than a warning (``--strict``)."""


_current = ReadOptions()


def current_read_options() -> ReadOptions:
    """The defaults ``load_frame`` applies now."""
    return _current


def use_read_options(options: ReadOptions) -> None:
    """Set the defaults for the rest of the process (the CLI, once per command)."""
    global _current
    _current = options


@contextmanager
def reading(options: ReadOptions) -> Iterator[ReadOptions]:
    """Apply ``options`` inside a ``with`` block, restoring the previous defaults after it."""
    previous = _current
    use_read_options(options)
    try:
        yield options
    finally:
        use_read_options(previous)
