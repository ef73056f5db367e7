"""kinrec.io.atomic: a file is replaced whole or not at all, and no temp file is left behind."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from kinrec.io import atomic


def test_write_bytes_replaces_the_file_and_leaves_only_it(tmp_path: Path) -> None:
    target = tmp_path / "a.bin"
    target.write_bytes(b"old")
    atomic.write_bytes(target, b"new content")
    assert target.read_bytes() == b"new content"
    assert list(tmp_path.iterdir()) == [target]


def test_failure_in_the_body_keeps_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "a.bin"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError, match="half"):
        with atomic.replacing(target) as tmp:
            assert tmp.parent == tmp_path and tmp.name == f"a.bin.tmp-{os.getpid()}"
            tmp.write_bytes(b"half")
            raise RuntimeError("half written")
    assert target.read_bytes() == b"old"
    assert list(tmp_path.iterdir()) == [target]


def test_rename_failure_is_an_os_error_and_cleans_up(tmp_path: Path) -> None:
    target = tmp_path / "folder"
    target.mkdir()
    (target / "inside").write_text("x")  # a non-empty folder cannot be replaced by a file
    with pytest.raises(OSError):
        atomic.write_bytes(target, b"data")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder"]


@pytest.mark.parametrize("durable, flushes", [(True, 2), (False, 0)])
def test_durable_write_flushes_file_and_folder(tmp_path: Path, monkeypatch, durable: bool,
                                               flushes: int) -> None:
    real, calls = os.fsync, []
    monkeypatch.setattr(os, "fsync", lambda fd: (calls.append(fd), real(fd)))
    atomic.write_bytes(tmp_path / "a.bin", b"x", durable=durable)
    assert len(calls) == flushes


@pytest.mark.skipif(not Path("/proc/sys/kernel/pid_max").exists(), reason="needs Linux's /proc")
def test_stale_temps_of_dead_writers_go_others_stay(tmp_path: Path) -> None:
    target = tmp_path / "db.h5"
    no_such_pid = int(Path("/proc/sys/kernel/pid_max").read_text()) + 1  # a writer that is gone
    stale = tmp_path / f"db.h5.tmp-{no_such_pid}"
    own = atomic.temp_path(target)
    live = tmp_path / f"db.h5.tmp-{os.getppid()}"
    unrelated = [tmp_path / "db.h5.tmp-12x", tmp_path / "other.h5.tmp-1"]
    for p in (stale, own, live, *unrelated):
        p.write_bytes(b"partial")
    atomic.remove_stale_temps(target)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in (live, *unrelated))
