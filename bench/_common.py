"""Helpers shared by the benchmark scripts: data paths, machine facts, and result sections.

Each ``bench/bench_<name>.py`` has ``main()`` which prints its figures and calls
``write_section(name, markdown)``; ``bench/run_all.py`` runs them all and assembles BENCHMARKS.md
from ``bench/results/*.md`` with the machine and date.
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("KINREC_SHARED", ROOT.parent / "shared"))
DATA = SHARED / "data"
REFERENCE = SHARED / "reference"
RESULTS = Path(__file__).resolve().parent / "results"


def need_shared() -> None:
    if not DATA.is_dir():
        sys.exit(f"bench: needs {DATA} (the real sensor data beside the project)")


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        kb = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f", {kb / 2**20:.0f} GiB"
    except (OSError, ValueError, IndexError):
        pass
    return f"{cpu}, {os.cpu_count()} cores{mem}, Python {platform.python_version()}, {platform.system()}"


def load_average() -> str:
    """The machine's load, for timing sections on a shared machine."""
    one, five, _ = os.getloadavg()
    return f"load average {one:.1f} (5 min {five:.1f}) on {os.cpu_count()} cores"


def now() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def median_p90(values: list[float]) -> tuple[float, float]:
    s = sorted(values)
    p90 = s[min(len(s) - 1, int(round(0.9 * (len(s) - 1))))]
    return statistics.median(s), p90


def write_section(name: str, markdown: str) -> Path:
    """Store one benchmark's markdown section (with its own date) for BENCHMARKS.md."""
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{name}.md"
    path.write_text(markdown.rstrip() + f"\n\n_Measured {now()} on {machine()}._\n")
    return path
