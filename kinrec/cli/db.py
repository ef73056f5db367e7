"""Inspect and edit a model database: info, list, show, remove, export.

Not built yet: planned in the global 3D issue.
"""

from __future__ import annotations

import typer

from kinrec.cli._planned import not_built

app = typer.Typer(no_args_is_help=True)


@app.command("info")
def info() -> None:
    """Summary of a database (not built yet)."""
    not_built("db info", "the global 3D issue")
