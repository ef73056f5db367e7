"""No lost writes (issue 14): concurrent creation, newer schemas, checksums, full disks, stale temporaries."""

from __future__ import annotations

import errno
import hashlib
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import h5py
import numpy as np
import pytest
from db_synthetic import make_view

from kinrec.cli.main import main
from kinrec.db import ModelDB
from kinrec.db import export as export_module
from kinrec.db import store as store_module
from kinrec.errors import DatabaseError
from kinrec.frame import Frame
from kinrec.io.pcd import write_pcd

REPEATS = 20

# A writer that trains one dataset into one database per line of stdin ("<dataset> <db>"), saying
# "waiting" just before it asks for the write lock and "done" after.
_WRITER = textwrap.dedent("""
    import sys
    from pathlib import Path
    from kinrec.db import ModelDB
    from kinrec.recognize.training import train_database

    lock = ModelDB._write_lock
    def announced(self):
        if not self._lock_depth:
            print("waiting", flush=True)
        return lock(self)
    ModelDB._write_lock = announced
    for line in sys.stdin:
        dataset, db = line.split()
        train_database(Path(dataset), Path(db), append=True, n_jobs=1)
        print("done", flush=True)
""")


def _dataset(root: Path, name: str, radius: float, seed: int) -> Path:
    """``root/<name>/v{0,1}.pcd``: two 400-point half-sphere views of one object."""
    rng = np.random.default_rng(seed)
    folder = root / name
    folder.mkdir(parents=True)
    for i in range(2):
        d = rng.normal(size=(400, 3))
        d[:, 2] = -np.abs(d[:, 2])
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        write_pcd(folder / f"v{i}.pcd", Frame(points=(radius * d + [0, 0, 0.8]).astype(np.float32)))
    return root


def _expect(proc: subprocess.Popen, word: str) -> None:
    line = proc.stdout.readline().strip()
    assert line == word, f"writer said {line!r}, expected {word!r}"


def test_two_writers_creating_one_database_both_land(tmp_path: Path) -> None:
    """Both writers wait on a lock held by the test until both are queued: neither may decide
    outside the lock that the database is new (the second then replaced the first's views)."""
    datasets = [_dataset(tmp_path / "a", "cup_a", 0.04, 1), _dataset(tmp_path / "b", "box_b", 0.07, 2)]
    writers = [subprocess.Popen([sys.executable, "-c", _WRITER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                text=True) for _ in datasets]
    try:
        for k in range(REPEATS):
            db = tmp_path / f"models_{k}.h5"
            holder = ModelDB.__new__(ModelDB)
            holder.path = db
            with holder._write_lock():  # both writers queue behind this
                for w, dataset in zip(writers, datasets):
                    w.stdin.write(f"{dataset} {db}\n")
                    w.stdin.flush()
                for w in writers:
                    _expect(w, "waiting")
                assert not db.exists()
            for w in writers:
                _expect(w, "done")
            stored = ModelDB(db)
            assert sorted(o[0] for o in stored.list_objects()) == ["box_b", "cup_a"], f"repetition {k}"
            assert len(stored.load()) == 4
            # Calibrated on what is stored: the last writer's thresholds cover both objects.
            per_object = stored.stats["per_object"]
            assert {name: v["views"] for name, v in per_object.items()} == {"box_b": 2, "cup_a": 2}
    finally:
        for w in writers:
            w.stdin.close()
            w.wait(30)


# -- a newer schema is refused by every writing command -------------------------------------------

@pytest.fixture
def newer(tmp_path: Path, rng) -> Path:  # noqa: ANN001
    path = tmp_path / "newer.h5"
    ModelDB.create(path).append([make_view(rng, index=i) for i in range(2)])
    with h5py.File(path, "r+") as f:
        f.attrs["schema_version"] = np.int64(99)
    return path


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_a_newer_schema_is_refused_by_every_library_write(newer: Path, rng) -> None:  # noqa: ANN001
    before = _digest(newer)
    db = ModelDB.__new__(ModelDB)
    db.path = newer
    writes = {
        "append": lambda: db.append([make_view(rng, index=5)]),
        "set_stats": lambda: db.set_stats({"accept": 1.0}),
        "remove": lambda: db.remove("coke_can_1"),
        "create overwrite": lambda: ModelDB.create(newer, overwrite=True),
        **{f"write_views {mode}": (lambda mode=mode: ModelDB.write_views(newer, [make_view(rng, index=6)],
                                                                         mode=mode))
           for mode in ("append", "new", "overwrite")},
    }
    for name, write in writes.items():
        with pytest.raises(DatabaseError, match="newer|already exists"):
            write()
        assert _digest(newer) == before, name


@pytest.mark.parametrize("flags", [("--append",), ("--overwrite",), ()], ids=["append", "overwrite", "plain"])
def test_a_newer_schema_is_refused_by_train(newer: Path, samples_dir: Path, capsys, flags) -> None:  # noqa: ANN001
    before = _digest(newer)
    rc = main(["train", str(samples_dir / "train"), "--db", str(newer), "--jobs", "1", *flags])
    err = capsys.readouterr().err
    assert rc == 2 and str(newer) in err and len(err.splitlines()) == 1, err
    assert _digest(newer) == before


def test_db_remove_refuses_a_newer_schema(newer: Path, capsys) -> None:  # noqa: ANN001
    before = _digest(newer)
    assert main(["db", "remove", str(newer), "coke_can_1"]) == 2
    assert "newer" in capsys.readouterr().err
    assert _digest(newer) == before


# -- replacing needs --overwrite -------------------------------------------------------------------

def test_train_onto_an_existing_database_needs_overwrite(tmp_path: Path, samples_dir: Path, capsys) -> None:
    db = tmp_path / "m.h5"
    assert main(["train", str(samples_dir / "train"), "--db", str(db), "--jobs", "1", "--json"]) == 0
    n = len(ModelDB(db).load())
    before = _digest(db)
    capsys.readouterr()
    assert main(["train", str(samples_dir / "train"), "--db", str(db), "--jobs", "1"]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert _digest(db) == before
    assert main(["train", str(samples_dir / "train"), "--db", str(db), "--jobs", "1", "--overwrite"]) == 0
    assert f"replaced the {n} views" in capsys.readouterr().err
    assert len(ModelDB(db).load()) == n


# -- silent bit rot is reported ---------------------------------------------------------------------

def _chunk_offset(path: Path, dataset: str) -> tuple[int, int]:
    with h5py.File(path, "r") as f:
        info = f[dataset].id.get_chunk_info(0)
    return info.byte_offset, info.size


def test_a_flipped_bit_in_a_numeric_dataset_is_reported(tmp_path: Path, rng) -> None:  # noqa: ANN001
    path = tmp_path / "m.h5"
    db = ModelDB.create(path)
    db.append([make_view(rng, index=i) for i in range(3)])
    offset, size = _chunk_offset(path, "descriptors/vfh")
    raw = bytearray(path.read_bytes())
    raw[offset + size // 2] ^= 0x10  # one bit of one stored value
    path.write_bytes(bytes(raw))
    with pytest.raises(DatabaseError, match="corrupt"):
        ModelDB(path).load()


def test_a_changed_text_value_is_reported(tmp_path: Path, rng) -> None:  # noqa: ANN001
    path = tmp_path / "m.h5"
    ModelDB.create(path).append([make_view(rng, index=i) for i in range(3)])
    with h5py.File(path, "r+") as f:  # a writer that bypasses kinrec (the hash is not updated)
        f["views/name"][1] = "someone_else"
    with pytest.raises(DatabaseError, match="checksum"):
        ModelDB(path)


def test_random_corruptions_are_refused_or_harmless(tmp_path: Path, rng) -> None:  # noqa: ANN001
    """30 random 64-byte corruptions: each is refused, or every stored value reads back the same."""
    path = tmp_path / "m.h5"
    ModelDB.create(path).append([make_view(rng, index=i) for i in range(6)], stats={"accept": 4.0})
    original = path.read_bytes()
    reference = ModelDB(path).load()
    silent = 0
    for k in range(30):
        raw = bytearray(original)
        at = int(rng.integers(0, len(raw) - 64))
        raw[at:at + 64] = rng.integers(0, 256, 64, dtype=np.uint8).tobytes()
        bad = tmp_path / f"bad_{k}.h5"
        bad.write_bytes(bytes(raw))
        try:
            got = ModelDB(bad).load()
        except DatabaseError:
            continue
        silent += 1
        for name in ("names", "categories", "colors", "sources", "centroids", "sizes", "n_points", "poses",
                     "cloud_points", "cloud_offsets", "cloud_normals", "view_ids"):
            np.testing.assert_array_equal(getattr(got, name), getattr(reference, name), err_msg=f"{name} @{at}")
        for key, values in reference.descriptors.items():
            np.testing.assert_array_equal(got.descriptors[key], values, err_msg=f"{key} @{at}")
        assert got.stats == reference.stats
    assert silent < 30  # the corruptions did hit stored bytes


# -- a full disk, a failed export, a killed writer's temporary ---------------------------------------

class _FullDisk:
    """A file whose writes fail with ENOSPC, as on a full disk."""

    def __init__(self, path: Path) -> None:
        self._fp = open(path, "wb")  # noqa: SIM115

    def write(self, data: bytes) -> int:
        self._fp.write(bytes(data)[: len(data) // 3])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def __enter__(self) -> _FullDisk:
        return self

    def __exit__(self, *exc: object) -> None:
        self._fp.close()


def test_a_full_disk_is_one_error_and_keeps_the_database(tmp_path: Path, rng, monkeypatch) -> None:  # noqa: ANN001
    path = tmp_path / "m.h5"
    db = ModelDB.create(path)
    db.append([make_view(rng, index=i) for i in range(3)])
    before = _digest(path)
    real_open = open
    monkeypatch.setattr(store_module, "open", lambda p, mode="r", *a, **k: _FullDisk(p) if "w" in mode and
                        ".tmp-" in str(p) else real_open(p, mode, *a, **k), raising=False)
    for write in (lambda: db.append([make_view(rng, index=9)]), lambda: db.remove("coke_can_1"),
                  lambda: ModelDB.write_views(tmp_path / "new.h5", [make_view(rng, index=8)])):
        with pytest.raises(DatabaseError, match="No space left on device"):
            write()
    assert _digest(path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.h5"]  # no temporary, no half database


def test_a_failed_export_leaves_no_partial_file(tmp_path: Path, rng, monkeypatch) -> None:  # noqa: ANN001
    path = tmp_path / "m.h5"
    ModelDB.create(path).append([make_view(rng, index=i) for i in range(3)])
    out = tmp_path / "dump.txt"

    def half(stream, *args) -> None:  # noqa: ANN001
        stream.write("# kinrec model database ...\n")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(export_module, "write_text", half)
    with pytest.raises(DatabaseError, match="No space left"):
        ModelDB(path).export_text(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.h5"]


def test_a_dead_writers_temporary_is_removed_on_open(tmp_path: Path, rng) -> None:  # noqa: ANN001
    path = tmp_path / "m.h5"
    ModelDB.create(path).append([make_view(rng)])
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True, check=True)
    stale = tmp_path / f"m.h5.tmp-{int(dead.stdout)}"
    stale.write_bytes(path.read_bytes())
    alive = tmp_path / f"m.h5.tmp-{os.getppid()}"  # a writer still running: its copy stays
    alive.write_bytes(b"in progress")
    ModelDB(path)
    assert not stale.exists()
    assert alive.exists()
