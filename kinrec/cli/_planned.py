"""Placeholder for a command whose issue has not landed: says so and exits 2."""

from __future__ import annotations

import typer


def not_built(name: str, issue: str) -> None:
    typer.echo(f"kinrec: '{name}' is planned ({issue}) and not built yet", err=True)
    raise typer.Exit(2)
