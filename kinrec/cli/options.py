"""Options shared by several commands; ``--method`` takes its choices from the pipeline registry.

The registry is imported only when a command runs or help is shown: importing every pipeline (Open3D
among them) would slow down every ``kinrec`` call, ``kinrec capture`` included.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer
from typer.models import OptionInfo

if TYPE_CHECKING:
    from kinrec.db.views import ModelViews
    from kinrec.recognize.registry import Method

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


def method_overrides(config_class: type, options: dict[str, object]) -> dict[str, object]:
    """The given command-line options that the method's config has (``--k`` means nothing to a
    method without neighbours)."""
    import dataclasses

    fields = {f.name for f in dataclasses.fields(config_class)}
    return {k: v for k, v in options.items() if v is not None and k in fields}


def method_models(method: Method, db: Path, config: Any) -> ModelViews:
    """The database's views as ``method`` reads them under its pipeline ``config``: only the
    descriptors it needs (``Method.needs``; every one for a method that combines whatever the
    database holds), with the approximate-kNN indexes of its own descriptors (docs/scale.md)."""
    from kinrec.db import ModelDB
    from kinrec.db.index import load_indexes

    models = ModelDB(db).load(descriptors=None if method.uses_every_descriptor else method.needs(config))
    load_indexes(models, db, method.descriptors)
    return models


def min_confidence_option() -> OptionInfo:
    return typer.Option(None, "--min-confidence", help="Accept a name only at this probability or above "
                        "(methods whose config has min_confidence, e.g. fused; default: calibrated).")
