"""Find and name objects in scenes against a model database.

Not built yet: planned in the global 3D issue.
"""

from __future__ import annotations

from kinrec.cli._planned import not_built


def command() -> None:
    not_built("recognize", "the global 3D issue")
