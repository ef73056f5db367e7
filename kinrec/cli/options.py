"""Options shared by several commands; ``--method`` takes its choices from the pipeline registry."""

from __future__ import annotations

import typer
from typer.models import OptionInfo

from kinrec.recognize.registry import DEFAULT_METHOD, methods

_METHOD_OPTIONS: list[OptionInfo] = []


def method_help() -> str:
    """``--method`` help: every registered method with its one-line summary."""
    return "Recognition method: " + "; ".join(f"{m.name} ({m.summary})" for m in methods()) + "."


def method_option() -> OptionInfo:
    """A ``--method/-m`` option (default ``vfh``) whose help lists the registered methods."""
    option = typer.Option(DEFAULT_METHOD, "--method", "-m", help=method_help())
    _METHOD_OPTIONS.append(option)
    return option


def refresh_method_help() -> None:
    """Re-list the registered methods in every ``--method`` help (a pipeline registered after the
    commands were defined, e.g. by a plugin or a test, shows in ``--help`` too)."""
    for option in _METHOD_OPTIONS:
        option.help = method_help()
