"""Database growth by shard files (kinrec.db.shards): above ``SHARD_ABOVE_BYTES`` an append writes a
new shard and replaces the small main file; the database reads as one, and a writer killed at any
moment leaves the old or the new complete version."""

from __future__ import annotations

import multiprocessing
import os
import random
import signal
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from db_synthetic import make_view

from kinrec.db import ModelDB, ModelViews, store
from kinrec.db.shards import manifest, shard_dir


@pytest.fixture
def sharded(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every database shards from its first append (the threshold is for real sizes)."""
    monkeypatch.setattr(store, "SHARD_ABOVE_BYTES", 0)


def _same(models: ModelViews, expected: ModelViews) -> None:
    for field in ("names", "categories", "colors", "sources", "centroids", "sizes", "n_points",
                  "cloud_offsets", "cloud_points"):
        np.testing.assert_array_equal(getattr(models, field), getattr(expected, field), err_msg=field)
    np.testing.assert_array_equal(models.poses, expected.poses)
    assert sorted(models.descriptors) == sorted(expected.descriptors)
    for k, v in expected.descriptors.items():
        np.testing.assert_array_equal(models.descriptors[k], v, err_msg=k)


def test_appends_become_shards_read_as_one_database(tmp_path: Path, rng, sharded) -> None:
    path = tmp_path / "db.h5"
    db = ModelDB.create(path)
    batches = [[make_view(rng, name=f"obj_{b}", index=i) for i in range(4)] for b in range(3)]
    ids = [db.append(batch, stats={"batch": b}) for b, batch in enumerate(batches)]
    assert ids == [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9, 10, 11]]
    with h5py.File(path, "r") as f:
        listed = manifest(f)
        assert [s["rows"] for s in listed] == [4, 4, 4]
        assert f["views/name"].is_virtual
    assert sorted(p.name for p in shard_dir(path).iterdir()) == [s["file"] for s in listed]
    models = db.load()
    _same(models, ModelViews.from_records([r for b in batches for r in b]))
    np.testing.assert_array_equal(models.view_ids, np.arange(12))
    assert db.stats == {"batch": 2}
    info = db.info()
    assert info["n_views"] == 12 and info["shards"] == 3
    assert info["size_bytes"] > path.stat().st_size
    assert [o[0] for o in db.list_objects()] == ["obj_0", "obj_1", "obj_2"]
    back = db.views_of("obj_1")
    np.testing.assert_array_equal(back[2].cloud, batches[1][2].cloud)
    assert back[2].meta == batches[1][2].meta


def test_write_views_append_reaches_the_shards_with_stats_of_old_and_new_views(tmp_path: Path, rng,
                                                                              sharded) -> None:
    """``train --append`` writes through ``write_views``: on a sharded database it adds a shard (the
    stored shards untouched) and calibrates on every stored view, old and new."""
    path = tmp_path / "db.h5"
    first = [make_view(rng, name="a", index=i) for i in range(3)]
    ModelDB.write_views(path, first, mode="new", stats={"n": 3})
    ModelDB(path).append([make_view(rng, name="b", index=0)])  # now sharded
    with h5py.File(path, "r") as f:
        before = manifest(f)
    seen: list[list[str]] = []

    def stats_of(models: ModelViews) -> dict:
        seen.append(sorted(set(models.names.tolist())))
        return {"n": len(models.names)}

    later = [make_view(rng, name="c", index=i) for i in range(2)]
    written = ModelDB.write_views(path, later, mode="append", stats=stats_of)
    assert written.view_ids == [4, 5] and written.n_views == 6 and written.stats == {"n": 6}
    assert seen == [["a", "b", "c"]]
    with h5py.File(path, "r") as f:
        after = manifest(f)
    assert after[:len(before)] == before and [s["rows"] for s in after[len(before):]] == [2]
    db = ModelDB(path)
    assert db.stats == {"n": 6} and len(db.load().names) == 6


def test_a_descriptor_added_later_is_nan_for_the_older_shards(tmp_path: Path, rng, sharded) -> None:
    db = ModelDB.create(tmp_path / "db.h5")
    db.append([make_view(rng, descriptors={"vfh": 308}, normals=False)])
    db.append([make_view(rng, descriptors={"vfh": 308, "crh": 90})])
    models = db.load()
    assert np.isnan(models.descriptors["crh"][0]).all() and not np.isnan(models.descriptors["crh"][1]).any()
    assert models.cloud_normals is None  # not every view has normals
    only = db.load(descriptors=("vfh",))
    assert list(only.descriptors) == ["vfh"]


def test_a_small_single_file_database_joins_by_a_link(tmp_path: Path, rng, monkeypatch) -> None:
    path = tmp_path / "db.h5"
    db = ModelDB.create(path)
    first = [make_view(rng, index=i) for i in range(3)]
    db.append(first)  # below the threshold: one file, as ever
    assert not shard_dir(path).exists()
    inode = path.stat().st_ino
    monkeypatch.setattr(store, "SHARD_ABOVE_BYTES", 0)
    second = [make_view(rng, index=i + 3) for i in range(2)]
    db.append(second)
    shard0 = sorted(shard_dir(path).iterdir())[0]
    assert shard0.stat().st_ino == inode  # the old file itself, not a copy
    _same(db.load(), ModelViews.from_records(first + second))


def test_remove_rebuilds_one_file_and_drops_the_shards(tmp_path: Path, rng, sharded) -> None:
    path = tmp_path / "db.h5"
    db = ModelDB.create(path)
    keep = [make_view(rng, name="keep", index=i) for i in range(2)]
    db.append(keep)
    db.append([make_view(rng, name="drop", index=5)])
    assert db.remove("drop") == 1
    assert not shard_dir(path).exists()
    _same(db.load(), ModelViews.from_records(keep))
    db.append([make_view(rng, name="more", index=7)])  # and it grows by shards again
    assert len(db.load()) == 3 and db.info()["shards"] == 2


def test_missing_shard_is_a_corrupt_database(tmp_path: Path, rng, sharded) -> None:
    path = tmp_path / "db.h5"
    db = ModelDB.create(path)
    db.append([make_view(rng)])
    db.append([make_view(rng)])
    sorted(shard_dir(path).iterdir())[-1].unlink()
    with pytest.raises(store.DatabaseError, match="shard files missing"):
        db.load()


def test_overwriting_create_removes_the_old_shards(tmp_path: Path, rng, sharded) -> None:
    path = tmp_path / "db.h5"
    ModelDB.create(path).append([make_view(rng)])
    ModelDB.create(path, overwrite=True)
    assert not shard_dir(path).exists() and len(ModelDB(path).load()) == 0


def _append_forever(path: str, seed: int) -> None:
    store.SHARD_ABOVE_BYTES = 0
    rng = np.random.default_rng(seed)
    db = ModelDB(path)
    while True:
        db.append([make_view(rng, name=f"o{i % 3}", n_cloud=400, index=i) for i in range(BATCH)])


BATCH = 20


def test_sigkill_at_random_moments_leaves_the_old_or_the_new_database(tmp_path: Path, rng) -> None:
    """30 writers killed at random moments: the database always reads back complete, with a whole
    number of batches, each batch exactly as written (the next writer cleans up after the dead)."""
    path = tmp_path / "db.h5"
    ModelDB.create(path)
    ctx = multiprocessing.get_context("fork")
    chooser = random.Random(30)
    lengths = []
    for trial in range(30):
        before = len(ModelDB(path).load())
        writer = ctx.Process(target=_append_forever, args=(str(path), trial))
        writer.start()
        time.sleep(chooser.uniform(0.05, 1.5))
        os.kill(writer.pid, signal.SIGKILL)
        writer.join()
        models = ModelDB(path).load()  # header and shard checks, every row read
        assert len(models) % BATCH == 0 and len(models) >= before
        lengths.append(len(models))
        np.testing.assert_array_equal(models.view_ids, np.arange(len(models)))
        assert np.all(np.diff(models.cloud_offsets) == 400)
    assert lengths[-1] > 0  # some appends landed
    listed = {s["file"] for s in manifest(h5py.File(path, "r"))}
    ModelDB(path).append([make_view(rng, name="o0")])  # the next writer removes dead writers' files
    on_disk = {p.name for p in shard_dir(path).iterdir()}
    assert listed < on_disk and len(on_disk - listed) == 1


@pytest.mark.parametrize("col", ["name", "meta"])
def test_a_damaged_shard_text_column_is_a_corrupt_database(tmp_path: Path, rng, sharded, col) -> None:
    """Each shard's text columns carry their own SHA-256 in the manifest, checked on every open
    through the main file's virtual columns (a sharded file is checked as an inline one is)."""
    from kinrec.errors import DatabaseError

    path = tmp_path / "db.h5"
    db = ModelDB.create(path)
    for b in range(2):
        db.append([make_view(rng, name=f"obj_{b}", index=i) for i in range(3)])
    listed = manifest(h5py.File(path, "r"))
    assert all(set(e["sha256"]) >= {"name", "meta"} for e in listed)
    with h5py.File(shard_dir(path) / listed[1]["file"], "r+") as s:  # bit rot in the second shard
        s[f"views/{col}"][1] = "obj_x" if col == "name" else '{"a": 1}'
    with pytest.raises(DatabaseError, match=f"/views/{col} of shard {listed[1]['file']} does not match"):
        ModelDB(path)
