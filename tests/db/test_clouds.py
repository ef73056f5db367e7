"""Clouds read on demand (kinrec.db.clouds, ``ModelDB.load(clouds="lazy")``): the same clouds as a
whole load, none read by ``load``, one read per view asked for (then cached), and the loaded version
stays readable while writers replace the file — in this process, a forked worker and an unpickled copy."""

from __future__ import annotations

import multiprocessing
import pickle
from pathlib import Path

import h5py
import numpy as np
import pytest
from db_synthetic import make_view

from kinrec.db import ModelDB, store
from kinrec.errors import DatabaseError


def _database(path: Path, rng: np.random.Generator, sharded: bool, monkeypatch, normals: bool = True) -> Path:  # noqa: ANN001
    if sharded:
        monkeypatch.setattr(store, "SHARD_ABOVE_BYTES", 0)
    ModelDB.write_views(path, [make_view(rng, name=f"o{i % 3}", category=f"c{i % 3}", index=i, normals=normals)
                               for i in range(7)], mode="new")
    for start in (7, 12):  # two appends: two shards (after the inline rows) when sharded
        ModelDB(path).append([make_view(rng, name=f"o{i % 3}", category=f"c{i % 3}", index=i, normals=normals)
                              for i in range(start, start + 5)])
    return path


@pytest.mark.parametrize("sharded", [False, True], ids=["one-file", "sharded"])
@pytest.mark.parametrize("normals", [True, False], ids=["normals", "no-normals"])
def test_lazy_clouds_are_the_stored_clouds(tmp_path: Path, rng, monkeypatch, sharded, normals) -> None:  # noqa: ANN001
    db = ModelDB(_database(tmp_path / "db.h5", rng, sharded, monkeypatch, normals))
    whole, lazy = db.load(clouds="memory"), db.load(clouds="lazy")
    assert whole.lazy_clouds is None and lazy.lazy_clouds is not None and lazy.cloud_points is None
    np.testing.assert_array_equal(lazy.cloud_offsets, whole.cloud_offsets)
    for i in range(len(whole)):
        np.testing.assert_array_equal(lazy.cloud(i), whole.cloud(i))
        if normals:
            np.testing.assert_array_equal(lazy.normals(i), whole.normals(i))
        else:
            assert lazy.normals(i) is None and whole.normals(i) is None
    keep = np.array([i % 2 == 1 for i in range(len(whole))])
    sub_lazy, sub_whole = lazy.subset(keep), whole.subset(keep)
    np.testing.assert_array_equal(sub_lazy.cloud_offsets, sub_whole.cloud_offsets)
    for i in range(len(sub_whole)):
        np.testing.assert_array_equal(sub_lazy.cloud(i), sub_whole.cloud(i))
    np.testing.assert_array_equal(lazy.subset(keep).subset([2, 0]).cloud(0), whole.cloud(5))


def test_load_reads_no_cloud_and_each_asked_view_once(tmp_path: Path, rng, monkeypatch) -> None:  # noqa: ANN001
    db = ModelDB(_database(tmp_path / "db.h5", rng, True, monkeypatch))
    reads: list[str] = []
    getitem = h5py.Dataset.__getitem__

    def counted(self, key, *args, **kwargs):  # noqa: ANN001, ANN202
        reads.append(self.name)
        return getitem(self, key, *args, **kwargs)

    monkeypatch.setattr(h5py.Dataset, "__getitem__", counted)
    models = db.load(clouds="lazy")
    assert not [r for r in reads if r in ("/clouds/points", "/clouds/normals")]
    assert "/descriptors/vfh" in reads  # the counter sees the reads load does make
    reads.clear()
    models.cloud(8)
    models.normals(8)
    assert reads == ["/clouds/points", "/clouds/normals"]  # one view, from its shard
    reads.clear()
    models.cloud(8)
    assert reads == [] and models.lazy_clouds.reads == 1  # the LRU cache


def test_auto_reads_clouds_lazily_only_for_large_databases(tmp_path: Path, rng, monkeypatch) -> None:  # noqa: ANN001
    db = ModelDB(_database(tmp_path / "db.h5", rng, False, monkeypatch))
    assert db.load().lazy_clouds is None  # a few kB: whole, as before
    n_points = int(db.load().cloud_offsets[-1])
    monkeypatch.setattr(store, "LAZY_CLOUDS_ABOVE_BYTES", 24 * n_points - 1)
    assert db.load().lazy_clouds is not None


@pytest.mark.parametrize("sharded", [False, True], ids=["one-file", "sharded"])
def test_lazy_clouds_survive_a_writer_replacing_the_database(tmp_path: Path, rng, monkeypatch, sharded) -> None:  # noqa: ANN001
    db = ModelDB(_database(tmp_path / "db.h5", rng, sharded, monkeypatch))
    whole, lazy = db.load(clouds="memory"), db.load(clouds="lazy")
    assert db.remove("o1") == 6  # rewrites the file (and deletes the shards) under the loaded views
    ModelDB.write_views(db.path, [make_view(rng, name="other", n_cloud=9)], mode="overwrite")
    for i in range(len(whole)):
        np.testing.assert_array_equal(lazy.cloud(i), whole.cloud(i))
    copy = pickle.loads(pickle.dumps(lazy))  # as a Dask worker gets it: opens the path again
    with pytest.raises(DatabaseError, match="replaced or removed after the database was loaded"):
        copy.cloud(0)


def _checksums(models, rows: list[int]) -> list[float]:  # noqa: ANN001
    return [float(models.cloud(i).astype(np.float64).sum()) for i in rows]


_FORKED = None


def _in_worker(rows: list[int]) -> list[float]:
    return _checksums(_FORKED, rows)


@pytest.mark.parametrize("sharded", [False, True], ids=["one-file", "sharded"])
def test_forked_workers_read_their_own_handles_of_the_loaded_files(tmp_path: Path, rng, monkeypatch, sharded) -> None:  # noqa: ANN001
    global _FORKED
    db = ModelDB(_database(tmp_path / "db.h5", rng, sharded, monkeypatch))
    whole, lazy = db.load(clouds="memory"), db.load(clouds="lazy")
    lazy.cloud(0)  # the parent has read through its handles before forking
    db.remove("o2")  # replaced before the workers start: they still read the loaded version
    _FORKED = lazy
    rows = list(range(len(whole)))
    try:
        with multiprocessing.get_context("fork").Pool(2) as pool:
            got = pool.map(_in_worker, [rows[0::2], rows[1::2]])
    finally:
        _FORKED = None
    assert got == [_checksums(whole, rows[0::2]), _checksums(whole, rows[1::2])]
    assert _checksums(lazy, rows) == _checksums(whole, rows)  # and the parent's handles still work
