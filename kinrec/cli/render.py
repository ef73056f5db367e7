"""Render a model view or scene to a PNG (planned with the Hough and 2D pipelines).

Not built yet: planned in the Hough/2D pipelines issue.
"""

from __future__ import annotations

from kinrec.cli._planned import not_built


def command() -> None:
    not_built("render", "the Hough/2D pipelines issue")
