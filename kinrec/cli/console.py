"""The one rich console every command prints through, plus JSON Lines output."""

from __future__ import annotations

import json
import math
import sys
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

console = Console(highlight=False, soft_wrap=True)  # lines are not cut at 80 columns in pipes
err_console = Console(stderr=True, highlight=False, soft_wrap=True)


def _default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return str(obj)


def _finite(obj: Any) -> Any:
    """``obj`` with every NaN / infinite float (also inside arrays) replaced by None."""
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.ndarray):
        return _finite(obj.tolist())
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


def emit_json(record: dict) -> None:
    """Print one JSON Lines record to stdout (flushed, so pipes see it at once).

    JSON has no NaN or infinity: a non-finite number (an unknown value) is written as ``null``.
    """
    try:
        text = json.dumps(record, default=_default, allow_nan=False)
    except ValueError:  # a NaN somewhere: the slow path replaces them
        text = json.dumps(_finite(record), default=_default, allow_nan=False)
    sys.stdout.write(text + "\n")
    sys.stdout.flush()


def warn(message: str) -> None:
    err_console.print(f"[yellow]kinrec: warning:[/yellow] {message}")


def note(message: str) -> None:
    err_console.print(f"[dim]kinrec:[/dim] {message}")


def plain_table(title: str | None = None) -> Table:
    """A table with a bold header and no rules: it fits an 80-column pipe without wrapping cells."""
    return Table(title=title, title_justify="left", box=None, pad_edge=False, header_style="bold")
