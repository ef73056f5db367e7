"""Score recognition on a dataset against ground truth.

Not built yet: planned in the evaluate issue.
"""

from __future__ import annotations

from kinrec.cli._planned import not_built


def command() -> None:
    not_built("evaluate", "the evaluate issue")
