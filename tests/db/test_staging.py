"""Streamed writes (kinrec.db.store.StagedViews, ModelDB.write_staged): views go to a staging file
as they come and it becomes the database in one rename — the same database, view for view, as the
in-memory write; a writer killed midway leaves the old database, and the next writer its files."""

from __future__ import annotations

import hashlib
import multiprocessing
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from db_synthetic import make_view

from kinrec.db import ModelDB, ModelViews, store
from kinrec.db.shards import shard_dir
from kinrec.db.store import StagedViews, stage_base
from kinrec.errors import DatabaseError


def _names_stats(stored: ModelViews) -> dict:
    """A stats function of what is stored (as calibration is): it must see old and new views."""
    return {"n": len(stored), "names": sorted(set(stored.names.tolist())),
            "vfh_sum": float(np.nansum(stored.descriptors["vfh"])) if "vfh" in stored.descriptors else 0.0}


def _assert_same(a: Path, b: Path) -> None:
    left, right = ModelDB(a).load(clouds="memory"), ModelDB(b).load(clouds="memory")
    for field in ("names", "categories", "colors", "sources", "centroids", "sizes", "n_points", "poses",
                  "cloud_offsets", "cloud_points", "view_ids"):
        np.testing.assert_array_equal(getattr(left, field), getattr(right, field), err_msg=field)
    assert (left.cloud_normals is None) == (right.cloud_normals is None)
    if left.cloud_normals is not None:
        np.testing.assert_array_equal(left.cloud_normals, right.cloud_normals)
    assert sorted(left.descriptors) == sorted(right.descriptors)
    for key in left.descriptors:
        np.testing.assert_array_equal(left.descriptors[key], right.descriptors[key], err_msg=key)
    assert left.stats == right.stats
    assert [r.meta for r in ModelDB(a).views_of(left.names[0])] == \
        [r.meta for r in ModelDB(b).views_of(left.names[0])]


def _batches(rng: np.random.Generator) -> list[list]:
    """Two writes: the second brings a new descriptor key, views without normals and a new object."""
    first = [make_view(rng, name=f"o{i % 3}", category=f"c{i % 3}", index=i,
                       descriptors={"vfh": 308, "crh": 90}) for i in range(11)]
    second = [make_view(rng, name=f"o{i % 4}", category=f"c{i % 4}", index=i, normals=i % 2 == 0,
                        descriptors={"vfh": 308, "fpfh_hue": 255}) for i in range(11, 20)]
    return [first, second]


def _stream(path: Path, records: list, mode: str) -> store.WriteResult:
    with StagedViews(path, batch=4) as staged:  # several flushes, and a partial last batch
        staged.add_many(records)
        return ModelDB.write_staged(staged, mode=mode, stats=_names_stats)


@pytest.mark.parametrize("sharded", [False, True], ids=["one-file", "sharded"])
def test_streamed_writes_give_the_in_memory_database(tmp_path: Path, rng, monkeypatch, sharded) -> None:  # noqa: ANN001
    if sharded:  # every append goes to a shard
        monkeypatch.setattr(store, "SHARD_ABOVE_BYTES", 0)
    first, second = _batches(rng)
    streamed, in_memory = tmp_path / "streamed.h5", tmp_path / "memory.h5"
    a = _stream(streamed, first, "new")
    b = ModelDB.write_views(in_memory, first, mode="new", stats=_names_stats)
    assert a.view_ids == b.view_ids == list(range(11)) and a.stats == b.stats
    _assert_same(streamed, in_memory)
    a = _stream(streamed, second, "append")
    b = ModelDB.write_views(in_memory, second, mode="append", stats=_names_stats)
    assert a.view_ids == b.view_ids == list(range(11, 20)) and a.n_views == b.n_views == 20
    assert a.stats == b.stats and a.stats["n"] == 20  # calibrated on old + new
    _assert_same(streamed, in_memory)
    assert shard_dir(streamed).is_dir() == sharded
    a = _stream(streamed, second, "overwrite")
    b = ModelDB.write_views(in_memory, second, mode="overwrite", stats=_names_stats)
    assert a.replaced == b.replaced == 20 and a.view_ids == list(range(9))
    _assert_same(streamed, in_memory)
    assert not shard_dir(streamed).exists()  # the overwritten database's shards went with it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["memory.h5", "streamed.h5"]  # no staging left


def test_a_new_streamed_write_onto_an_existing_database_is_refused(tmp_path: Path, views) -> None:  # noqa: ANN001
    path = tmp_path / "db.h5"
    ModelDB.write_views(path, views(n=2), mode="new")
    before = hashlib.sha256(path.read_bytes()).hexdigest()
    with StagedViews(path) as staged, pytest.raises(DatabaseError, match="already exists"):
        staged.add_many(views(n=3))
        ModelDB.write_staged(staged, mode="new")
    assert hashlib.sha256(path.read_bytes()).hexdigest() == before
    assert [p.name for p in tmp_path.iterdir()] == ["db.h5"]  # the staging file was discarded


def test_contradicting_labels_are_refused_while_staging_and_against_the_stored(tmp_path: Path, views) -> None:  # noqa: ANN001
    path = tmp_path / "db.h5"
    with StagedViews(path) as staged:
        staged.add_many(views(n=2))
        with pytest.raises(DatabaseError, match="labelled category 'soda_can'"):
            staged.add(views(n=1, category="bottle")[0])
    ModelDB.write_views(path, views(n=2), mode="new")
    with StagedViews(path) as staged, pytest.raises(DatabaseError, match="stored as category 'soda_can'"):
        staged.add_many(views(n=2, category="bottle"))
        ModelDB.write_staged(staged, mode="append")
    assert len(ModelDB(path).load()) == 2


def _stage_forever(path: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    staged = StagedViews(path, batch=8)
    i = 0
    while True:  # killed by the test: a streamed write that never commits
        staged.add(make_view(rng, name="o1", index=i, n_cloud=400))
        i += 1


def test_a_streamed_write_killed_midway_leaves_the_old_database(tmp_path: Path, views) -> None:  # noqa: ANN001
    path = tmp_path / "db.h5"
    ModelDB.write_views(path, views(n=3), mode="new", stats={"accept": 1.0})
    before = hashlib.sha256(path.read_bytes()).hexdigest()
    writer = multiprocessing.get_context("fork").Process(target=_stage_forever, args=(str(path), 1))
    writer.start()
    stage = Path(f"{stage_base(path)}.tmp-{writer.pid}")  # the writer's staging file
    deadline = time.monotonic() + 60
    while (not stage.exists() or stage.stat().st_size < 200_000) and time.monotonic() < deadline:
        time.sleep(0.05)  # until some batches are on disk
    assert writer.is_alive() and stage.exists()
    os.kill(writer.pid, signal.SIGKILL)
    writer.join()
    assert hashlib.sha256(path.read_bytes()).hexdigest() == before  # the old database, untouched
    assert ModelDB(path).stats == {"accept": 1.0}
    assert not stage.exists()  # opening it removed the dead writer's staging file
    writer = multiprocessing.get_context("fork").Process(target=_stage_forever, args=(str(path), 2))
    writer.start()
    stage = Path(f"{stage_base(path)}.tmp-{writer.pid}")
    while not stage.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    os.kill(writer.pid, signal.SIGKILL)
    writer.join()
    ModelDB.write_views(path, views(n=1), mode="append")  # the next writer removes it too
    assert sorted(p.name for p in tmp_path.iterdir()) == ["db.h5"]
    assert len(ModelDB(path).load()) == 4
