"""Reading small text files (camera files, ground truth) that may be hostile: size-limited, bracket
depth checked before any parser sees them, every parser failure one line naming the file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from kinrec.errors import InputError
from kinrec.files import read_bytes

__all__ = ["MAX_NESTING", "parse_json", "read_text"]

MAX_NESTING = 64
"""Bracket depth: camera files nest 3 deep, ground truth 6; 100,000 deep is an attack on the parser."""


def read_text(path: str | Path, what: str, limit: int) -> str:
    """The UTF-8 text of ``path`` (a ``what``, e.g. "camera file") of at most ``limit`` bytes and
    ``MAX_NESTING`` bracket levels. Brackets inside strings count too, which only a file no tool
    wrote would notice; the check runs first because YAML's parser takes seconds on 100,000 levels.

    Raises ``InputError`` naming the file when it is missing, a folder, too large, unreadable or too deep.
    """
    try:
        text = read_bytes(path, what, limit).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"cannot read {what} ({exc})", path) from None
    codes = np.frombuffer(text.encode("utf-8", "replace"), dtype=np.uint8)
    step = np.isin(codes, (ord("["), ord("{"))).astype(np.int32) - np.isin(codes, (ord("]"), ord("}")))
    if len(step) and int(np.cumsum(step).max()) > MAX_NESTING:
        raise InputError(f"{what} is nested too deeply (over {MAX_NESTING} levels)", path)
    return text


def parse_json(text: str, path: str | Path, what: str) -> Any:
    """``json.loads`` with every failure (syntax, recursion, an integer literal too long to convert)
    as one ``InputError`` naming the file. NaN and Infinity parse; the caller checks its numbers."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{what} is not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}",
                         path) from None
    except RecursionError:
        raise InputError(f"{what} is nested too deeply", path) from None
    except ValueError as exc:  # e.g. an integer literal longer than Python converts
        raise InputError(f"{what} holds an unreadable number ({str(exc)[:60]})", path) from None
