"""Typed pipeline configurations: the papers' defaults, overridable from a TOML file and the CLI.

Each pipeline owns one frozen dataclass (``SegmentConfig``, ``VfhConfig``, ...). This module only
knows how to layer overrides onto any of them::

    cfg = load_config(VfhConfig, toml_path, section="vfh", overrides={"k": 7})
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

from kinrec.errors import InputError
from kinrec.files import read_bytes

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
        if hint is float:
            number = float(value)
            if not math.isfinite(number):
                raise ValueError("not a finite number")
            return number
        if hint in (int, str):
            return hint(value)
        if origin is tuple:
            if args[-1] is not Ellipsis and len(value) != len(args):
                raise ValueError(f"needs {len(args)} values, got {len(value)}")
            return tuple(_coerce(v, args[0] if args[-1] is Ellipsis else a, name, source)
                         for v, a in zip(value, args if args[-1] is not Ellipsis else [args[0]] * len(value)))
        if isinstance(hint, type) and dataclasses.is_dataclass(hint) and isinstance(value, dict):
            return apply_overrides(hint(), value, source)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InputError(f"option {name!r}: cannot use {_short(value)} ({exc})", _where(name, source)) from None
    return value


def _where(name: str, source: str) -> str:
    """What an error names: the TOML file, or the ``--option`` when the value came from the command line."""
    return f"--{name.replace('_', '-')}" if source == "command line" else source


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def apply_overrides(cfg: C, overrides: dict[str, Any], source: str = "command line",
                    positive: tuple[str, ...] = ()) -> C:
    """A copy of ``cfg`` with ``overrides`` (keys = field names, dashes allowed) applied.

    ``positive``: fields that must be > 0 (a length or radius); an override <= 0 raises ``InputError``
    naming ``source`` (the TOML file, or the ``--option`` on the command line).
    """
    if not isinstance(overrides, dict):
        raise InputError(f"expected a table of options, got {type(overrides).__name__} {_short(overrides)}",
                         source)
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
        if field_name in positive and not changes[field_name] > 0:
            raise InputError(f"{field_name} must be > 0, got {value!r}", _where(field_name, source))
    return dataclasses.replace(cfg, **changes)  # type: ignore[type-var]


CONFIG_LIMIT = 1 << 20
"""Largest config file read (bytes): a real one is a few hundred."""


@dataclasses.dataclass(frozen=True)
class ConfigFile:
    """A TOML config file read once: its path (for messages) and its top-level table.

    Read it once when several configs come from one file: ``--config <(...)`` is a pipe, which a
    second open would wait on for ever.
    """

    path: Path
    tables: dict[str, Any]


def read_config(path: Path | ConfigFile) -> ConfigFile:
    """The TOML file at ``path`` (at most ``CONFIG_LIMIT`` bytes; a pipe or device works too); a
    file already read (a ``ConfigFile``) is returned as it is, so a caller reads a file only once.

    Raises ``InputError`` naming the file: missing, a folder, too large, not UTF-8, not valid TOML.
    """
    if isinstance(path, ConfigFile):
        return path
    try:
        tables = tomllib.loads(read_bytes(path, "TOML config file", CONFIG_LIMIT).decode("utf-8"))
    except UnicodeDecodeError:
        raise InputError("not a TOML config file (not UTF-8 text)", path) from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {' '.join(str(exc).split())}", path) from None
    return ConfigFile(Path(path), tables)


def load_config(cls: type[C], path: Path | ConfigFile | None = None, section: str | None = None,
                overrides: dict[str, Any] | None = None, positive: tuple[str, ...] = ()) -> C:
    """``cls()`` with the TOML file's ``[section]`` table (or top level) and then ``overrides``.

    ``path``: a TOML file, or one already read (``read_config``). ``positive`` names fields that must
    be > 0 (see ``apply_overrides``); every float must be finite.
    """
    cfg = cls()
    if path is not None:
        file = read_config(path)
        path, data = file.path, file.tables
        if section is not None:
            data = data.get(section, {})
            if not isinstance(data, dict):
                raise InputError(f"[{section}] must be a table of options, got {type(data).__name__} "
                                 f"{_short(data)}", path)
        cfg = apply_overrides(cfg, data, str(path), positive)
    if overrides:
        cfg = apply_overrides(cfg, overrides, positive=positive)
    return cfg


def config_dict(cfg: Any) -> dict[str, Any]:
    """The config as a plain dict (for JSON reports)."""
    return dataclasses.asdict(cfg)
