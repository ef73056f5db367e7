"""Segment scenes into tables and objects.

Not built yet: planned in the foundation issue.
"""

from __future__ import annotations

from kinrec.cli._planned import not_built


def command() -> None:
    not_built("segment", "the foundation issue")
