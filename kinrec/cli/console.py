"""The one rich console every command prints through, plus JSON Lines output."""

from __future__ import annotations

import json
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


def emit_json(record: dict) -> None:
    """Print one JSON Lines record to stdout (flushed, so pipes see it at once)."""
    sys.stdout.write(json.dumps(record, default=_default, allow_nan=False) + "\n")
    sys.stdout.flush()


def warn(message: str) -> None:
    err_console.print(f"[yellow]kinrec: warning:[/yellow] {message}")


def note(message: str) -> None:
    err_console.print(f"[dim]kinrec:[/dim] {message}")


def plain_table(title: str | None = None) -> Table:
    """A table with a bold header and no rules: it fits an 80-column pipe without wrapping cells."""
    return Table(title=title, title_justify="left", box=None, pad_edge=False, header_style="bold")
