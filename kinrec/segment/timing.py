"""Per-stage wall-clock timing of a segmentation (``Segmentation.ms``)."""

from __future__ import annotations

import time


class StageClock:
    """``lap(name)`` adds the milliseconds since the previous lap to ``ms[name]``; ``done()`` adds
    ``total`` (the sum of the stages) and returns the dict."""

    def __init__(self) -> None:
        self.ms: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, name: str) -> None:
        t = time.perf_counter()
        self.ms[name] = self.ms.get(name, 0.0) + (t - self._t) * 1e3
        self._t = t

    def done(self) -> dict[str, float]:
        self.ms["total"] = sum(v for k, v in self.ms.items() if k != "total")
        return self.ms
