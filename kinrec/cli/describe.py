"""Print descriptors (VFH, CRH, FPFH+hue, H-S histogram) of whole views.

Not built yet: planned in the global 3D issue.
"""

from __future__ import annotations

from kinrec.cli._planned import not_built


def command() -> None:
    not_built("describe", "the global 3D issue")
