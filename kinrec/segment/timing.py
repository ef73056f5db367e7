"""Per-stage timing of a segmentation (``Segmentation.ms``).

``CLOCK`` is wall-clock time (``time.perf_counter``) by default; a benchmark on a loaded machine may set
it to ``time.process_time`` (CPU time of the process, i.e. of its one thread) before timing.
"""

from __future__ import annotations

import time
from collections.abc import Callable

CLOCK: Callable[[], float] = time.perf_counter
"""The clock every ``StageClock`` reads (seconds)."""


class StageClock:
    """``lap(name)`` adds the milliseconds since the previous lap to ``ms[name]``; ``done()`` adds
    ``total`` (the sum of the stages) and returns the dict."""

    def __init__(self) -> None:
        self.ms: dict[str, float] = {}
        self._t = CLOCK()

    def lap(self, name: str) -> None:
        t = CLOCK()
        self.ms[name] = self.ms.get(name, 0.0) + (t - self._t) * 1e3
        self._t = t

    def done(self) -> dict[str, float]:
        self.ms["total"] = sum(v for k, v in self.ms.items() if k != "total")
        return self.ms
