"""Options shared by several commands; ``--method`` takes its choices from the pipeline registry.

The registry is imported only when a command runs or help is shown: importing every pipeline (Open3D
among them) would slow down every ``kinrec`` call, ``kinrec capture`` included.
"""

from __future__ import annotations

import typer
from typer.models import OptionInfo

_METHOD_OPTIONS: list[OptionInfo] = []


def method_help() -> str:
    """``--method`` help: every registered method with its one-line summary, the default first."""
    from kinrec.recognize.registry import DEFAULT_METHOD, methods

    return (f"Recognition method (default {DEFAULT_METHOD}): "
            + "; ".join(f"{m.name} ({m.summary})" for m in methods()) + ".")


def method_option() -> OptionInfo:
    """A ``--method/-m`` option (None: the registry's default) whose help lists the registered
    methods (filled in by ``refresh_method_help``)."""
    option = typer.Option(None, "--method", "-m", help="Recognition method.", show_default=False)
    _METHOD_OPTIONS.append(option)
    return option


def resolve_method(name: str | None) -> str:
    """``--method``'s value, the registry's default when not given (InputError for unknown names)."""
    from kinrec.recognize.registry import DEFAULT_METHOD, get_method

    return get_method(name or DEFAULT_METHOD).name


def refresh_method_help() -> None:
    """List the registered methods in every ``--method`` help (a pipeline registered after the
    commands were defined, e.g. by a plugin or a test, shows in ``--help`` too)."""
    for option in _METHOD_OPTIONS:
        option.help = method_help()
