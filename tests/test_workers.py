"""`--jobs` workers die with their parent: SIGKILL the parent, the workers are gone within seconds."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

GONE_WITHIN = 5.0  # s

# A parent that starts a pool of 2 (optionally with die_with_parent), prints the worker pids, then waits.
_PARENT = textwrap.dedent("""
    import sys, time
    from concurrent.futures import ProcessPoolExecutor
    from kinrec.workers import die_with_parent
    init = die_with_parent if sys.argv[1] == "guarded" else None
    pool = ProcessPoolExecutor(max_workers=2, initializer=init)
    [f.result() for f in [pool.submit(time.sleep, 0.3) for _ in range(4)]]
    print(" ".join(map(str, sorted(pool._processes))), flush=True)
    futures = [pool.submit(time.sleep, 120) for _ in range(2)]
    time.sleep(120)
""")


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"  # a zombie has exited; only its entry waits to be reaped


def _wait_gone(pids: list[int], seconds: float) -> list[int]:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        left = [p for p in pids if _alive(p)]
        if not left:
            return []
        time.sleep(0.1)
    return [p for p in pids if _alive(p)]


def _kill(pids: list[int]) -> None:
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def _start(mode: str) -> tuple[subprocess.Popen, list[int]]:
    parent = subprocess.Popen([sys.executable, "-c", _PARENT, mode], stdout=subprocess.PIPE, text=True)
    line = parent.stdout.readline()
    workers = [int(p) for p in line.split()]
    assert len(workers) == 2, line
    return parent, workers


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to see the workers")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_workers_die_with_a_killed_parent(sig: int) -> None:
    parent, workers = _start("guarded")
    try:
        parent.send_signal(sig)
        parent.wait(10)
        assert _wait_gone(workers, GONE_WITHIN) == [], "workers outlived their parent"
    finally:
        _kill(workers)


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to see the workers")
def test_without_the_guard_workers_outlive_the_parent() -> None:
    """The control: a plain pool's workers stay alive after a SIGKILL (what the guard fixes)."""
    parent, workers = _start("plain")
    try:
        parent.kill()
        parent.wait(10)
        assert _wait_gone(workers, 1.5) != []
    finally:
        _kill(workers)


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError):
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to see the workers")
def test_train_jobs_workers_die_when_train_is_killed(tmp_path: Path) -> None:
    """The real command: `kinrec train --jobs 2` SIGKILLed while its workers describe views."""
    from kinrec.frame import Frame
    from kinrec.io.pcd import write_pcd

    rng = np.random.default_rng(3)
    for obj in range(2):
        folder = tmp_path / "views" / f"thing_{obj}"
        folder.mkdir(parents=True)
        for i in range(12):  # dense views: each takes a while to describe
            pts = (rng.normal(size=(60_000, 3)) * 0.04 + [0, 0, 0.8]).astype(np.float32)
            write_pcd(folder / f"v{i}.pcd", Frame(points=pts))
    train = subprocess.Popen([sys.executable, "-c", "from kinrec.cli.main import run; run()", "train",
                              str(tmp_path / "views"), "--db", str(tmp_path / "db.h5"), "--jobs", "2"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 60
        while len(workers) < 2 and time.monotonic() < deadline and train.poll() is None:
            time.sleep(0.2)
            workers = _children(train.pid)
        assert len(workers) >= 2, "train never started its workers"
        train.kill()
        train.wait(10)
        assert _wait_gone(workers, GONE_WITHIN) == [], "train's workers outlived it"
    finally:
        train.kill()
        _kill(workers)
