"""Start-up time of the command line: `kinrec --help` and `--version`, warm (the OS file cache holds
the installed files), median of 5 fresh processes each, next to a bare `python -c pass` on the same
machine at the same moment (the load of the machine moves both alike)."""

from __future__ import annotations

import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, write_section  # noqa: E402

RUNS = 5


def _times(argv: list[str]) -> tuple[list[float], list[float]]:
    """(wall seconds, CPU seconds user + system) of RUNS fresh processes. CPU time does not grow
    when other processes share the cores, so it is the figure comparable across machine loads."""
    subprocess.run(argv, capture_output=True, check=False)  # warm the file cache
    wall, cpu = [], []
    for _ in range(RUNS):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = time.perf_counter()
        subprocess.run(argv, capture_output=True, check=True)
        wall.append(time.perf_counter() - t)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    kinrec = str(Path(sys.executable).with_name("kinrec"))
    rows = [("`python -c pass` (interpreter alone)", [sys.executable, "-c", "pass"]),
            ("`kinrec --help`", [kinrec, "--help"]),
            ("`kinrec --version`", [kinrec, "--version"]),
            ("`kinrec segment --help` (imports the command)", [kinrec, "segment", "--help"])]
    load = os.getloadavg()[0]
    lines = ["## Command-line start-up (`kinrec --help`)", "",
             f"Warm, {RUNS} fresh processes each (median, max); load average {load:.1f} on "
             f"{os.cpu_count()} cores while measuring (wall time grows with it; CPU time does not).", "",
             "| command | wall median s | wall max s | CPU median s |", "|---|---|---|---|"]
    for label, argv in rows:
        wall, cpu = _times(argv)
        lines.append(f"| {label} | {statistics.median(wall):.3f} | {max(wall):.3f} | {statistics.median(cpu):.3f} |")
        print(label, f"{statistics.median(wall):.3f} wall, {statistics.median(cpu):.3f} CPU")
    lines += ["", "Commands are imported only when one runs or shows its own help (`kinrec/cli/main.py`'s "
              "`LazyGroup`), and `kinrec` itself no longer imports numpy, so `--help` and `--version` "
              "load typer and rich only. Before (main at 2f5df82, every command and Open3D imported up front), "
              "measured the same way on 2026-12-17 at load 12: `kinrec --help` 14.5 s wall, 4.04 s CPU "
              "(issue 11: 3.2 s warm on an idle machine). The 0.5 s target is for an idle machine; "
              "on this shared one compare the CPU column, or the ratio to the bare interpreter."]
    write_section("cli", "\n".join(lines))
    print(machine())


if __name__ == "__main__":
    main()
