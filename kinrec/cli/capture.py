"""Capture or convert frames from an OpenNI2 device or .oni recording.

Not built yet: planned in the OpenNI2 issue.
"""

from __future__ import annotations

from kinrec.cli._planned import not_built


def command() -> None:
    not_built("capture", "the OpenNI2 issue")
