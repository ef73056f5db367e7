"""Streamed training (``train_database(stream=True)``, the default): views written to a staging file
as they are described give the database the in-memory path gives, for every ``--jobs``; a ``train``
killed midway leaves the old database; recognition on the database with its clouds read on demand
names the scene as with every cloud in memory."""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from kinrec.db import ModelDB
from kinrec.db.store import stage_base
from kinrec.recognize import make_recognizer
from kinrec.recognize.training import train_database


def _assert_same_database(a: Path, b: Path) -> None:
    """Same views in the same order, with the same descriptors, clouds, normals and thresholds."""
    left, right = ModelDB(a).load(clouds="memory"), ModelDB(b).load(clouds="memory")
    for field in ("names", "categories", "colors", "sources", "centroids", "sizes", "n_points", "poses",
                  "cloud_offsets", "cloud_points", "cloud_normals", "view_ids"):
        np.testing.assert_array_equal(getattr(left, field), getattr(right, field), err_msg=field)
    assert sorted(left.descriptors) == sorted(right.descriptors)
    for key in left.descriptors:
        np.testing.assert_array_equal(left.descriptors[key], right.descriptors[key], err_msg=key)
    assert left.stats == right.stats


@pytest.mark.parametrize("jobs", [1, 2])
def test_streamed_training_gives_the_in_memory_database(tmp_path: Path, samples_dir: Path, jobs: int) -> None:
    train = samples_dir / "train"
    first = [train / "vfh_100.919.00", train / "milk"]
    for name, stream in (("streamed.h5", True), ("memory.h5", False)):
        out = train_database(first[0], tmp_path / name, n_jobs=jobs, stream=stream)
        assert out.views_added == 3
        # an append: calibrated on old + new views, the new ones numbered after the old
        out = train_database(train, tmp_path / name, n_jobs=jobs, stream=stream, append=True)
        assert out.views_added == 10 and out.views_total == 13
    _assert_same_database(tmp_path / "streamed.h5", tmp_path / "memory.h5")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["memory.h5", "streamed.h5"]  # nothing staged left


def test_recognition_with_clouds_read_on_demand_names_the_scene_as_loaded_whole(
        tmp_path: Path, samples_dir: Path, scene) -> None:  # noqa: ANN001
    train_database(samples_dir / "train", tmp_path / "m.h5", n_jobs=1)
    db = ModelDB(tmp_path / "m.h5")
    whole, lazy = db.load(clouds="memory"), db.load(clouds="lazy")
    for method in ("vfh", "fpfh-hue"):
        want = make_recognizer(method, whole).recognize(scene).detections
        got = make_recognizer(method, lazy).recognize(scene).detections
        assert [d.name for d in got] == [d.name for d in want] and any(d.name == "milk" for d in want)
        for g, w in zip(got, want):
            assert g.distance == w.distance and g.confidence == w.confidence
            assert (g.pose is None) == (w.pose is None)
            if w.pose is not None:
                np.testing.assert_array_equal(g.pose, w.pose)
    assert lazy.lazy_clouds.reads > 0  # ICP / verification read candidates' clouds from the file


_SLOW_TRAIN = """
import sys, time
from pathlib import Path
from kinrec.recognize import training
describe = training.describe_job
def slow(*args, **kwargs):
    record = describe(*args, **kwargs)
    print("described", flush=True)
    time.sleep(0.3)
    return record
training.describe_job = slow
training.train_database(Path(sys.argv[1]), Path(sys.argv[2]), n_jobs=1, append=True)
"""


def test_a_streamed_train_killed_midway_leaves_the_old_database(tmp_path: Path, samples_dir: Path) -> None:
    db = tmp_path / "m.h5"
    train_database(samples_dir / "train" / "milk", db, n_jobs=1)
    before = hashlib.sha256(db.read_bytes()).hexdigest()
    proc = subprocess.Popen([sys.executable, "-c", _SLOW_TRAIN, str(samples_dir / "train"), str(db)],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        for _ in range(5):  # some views described and staged (a batch may still be in memory)
            assert proc.stdout.readline().strip() == "described"
        stage = Path(f"{stage_base(db)}.tmp-{proc.pid}")
        assert stage.exists() and proc.poll() is None
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert hashlib.sha256(db.read_bytes()).hexdigest() == before  # the old database, untouched
    assert stage.exists()  # what the killed train left
    time.sleep(0.1)
    out = train_database(samples_dir / "train" / "vfh_100.919.00", db, n_jobs=1, append=True)
    assert out.views_total == 4  # 1 old + 3 new: nothing of the killed train
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.h5"]  # the next write removed its file
