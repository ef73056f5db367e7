"""Typed pipeline configurations: the papers' defaults, overridable from a TOML file and the CLI.

Each pipeline owns one frozen dataclass (``SegmentConfig``, ``VfhConfig``, ...). This module only
knows how to layer overrides onto any of them::

    cfg = load_config(VfhConfig, toml_path, section="vfh", overrides={"k": 7})
"""

from __future__ import annotations

import dataclasses
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

from kinrec.errors import InputError

C = TypeVar("C")


def _coerce(value: Any, hint: Any, name: str, source: str) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        hint = next(a for a in args if a is not type(None))
        origin, args = typing.get_origin(hint), typing.get_args(hint)
    try:
        if hint is bool:
            if isinstance(value, str):
                return value.lower() in ("1", "true", "yes", "on")
            return bool(value)
        if hint in (int, float, str):
            return hint(value)
        if origin is tuple:
            return tuple(_coerce(v, args[0] if args[-1] is Ellipsis else a, name, source)
                         for v, a in zip(value, args if args[-1] is not Ellipsis else [args[0]] * len(value)))
        if isinstance(hint, type) and dataclasses.is_dataclass(hint) and isinstance(value, dict):
            return apply_overrides(hint(), value, source)
    except (TypeError, ValueError) as exc:
        raise InputError(f"option {name!r}: cannot use {value!r} ({exc})", source) from None
    return value


def apply_overrides(cfg: C, overrides: dict[str, Any], source: str = "command line") -> C:
    """A copy of ``cfg`` with ``overrides`` (keys = field names, dashes allowed) applied."""
    hints = typing.get_type_hints(type(cfg))
    names = {f.name for f in dataclasses.fields(cfg)}  # type: ignore[arg-type]
    changes = {}
    for key, value in overrides.items():
        if value is None:
            continue
        field_name = key.replace("-", "_")
        if field_name not in names:
            raise InputError(f"unknown option {key!r} for {type(cfg).__name__}; "
                             f"known: {', '.join(sorted(names))}", source)
        changes[field_name] = _coerce(value, hints[field_name], key, source)
    return dataclasses.replace(cfg, **changes)  # type: ignore[type-var]


def load_config(cls: type[C], path: Path | None = None, section: str | None = None,
                overrides: dict[str, Any] | None = None) -> C:
    """``cls()`` with the TOML file's ``[section]`` table (or top level) and then ``overrides``."""
    cfg = cls()
    if path is not None:
        try:
            data = tomllib.loads(Path(path).read_text())
        except FileNotFoundError:
            raise InputError("config file not found", path) from None
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"not valid TOML: {exc}", path) from None
        if section is not None:
            data = data.get(section, {})
        cfg = apply_overrides(cfg, data, str(path))
    if overrides:
        cfg = apply_overrides(cfg, overrides)
    return cfg


def config_dict(cfg: Any) -> dict[str, Any]:
    """The config as a plain dict (for JSON reports)."""
    return dataclasses.asdict(cfg)
