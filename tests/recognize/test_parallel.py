"""Where training runs (kinrec.recognize.parallel): in process, a local pool, or a Dask cluster of
worker processes — the same database every way."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kinrec.db import ModelDB
from kinrec.errors import InputError
from kinrec.recognize.parallel import InProcess, open_executor
from kinrec.recognize.training import train_database


def _square(x: int) -> int:
    return x * x


def _assert_same_database(a: Path, b: Path) -> None:
    """Same views in the same order, with the same descriptors, clouds and thresholds."""
    left, right = ModelDB(a).load(), ModelDB(b).load()
    for field in ("names", "categories", "colors", "sources", "centroids", "sizes", "n_points", "poses",
                  "cloud_offsets", "cloud_points", "view_ids"):
        np.testing.assert_array_equal(getattr(left, field), getattr(right, field), err_msg=field)
    assert sorted(left.descriptors) == sorted(right.descriptors)
    for key in left.descriptors:
        np.testing.assert_array_equal(left.descriptors[key], right.descriptors[key], err_msg=key)
    assert left.stats == right.stats


def test_in_process_and_pool_map_in_order() -> None:
    with open_executor(1) as (executor, in_process):
        assert in_process and isinstance(executor, InProcess)
        assert list(executor.map(_square, range(5))) == [0, 1, 4, 9, 16]
    with open_executor(2) as (executor, in_process):
        assert not in_process
        assert list(executor.map(_square, range(20), chunksize=3)) == [x * x for x in range(20)]


def test_no_dask_without_a_scheduler(tmp_path: Path, samples_dir: Path) -> None:
    """Training without --scheduler never imports dask (it is an optional extra)."""
    code = ("import sys; from pathlib import Path; from kinrec.recognize.training import train_database; "
            f"train_database(Path({str(samples_dir / 'train' / 'milk')!r}), Path({str(tmp_path / 'm.h5')!r}), "
            "n_jobs=1); print(any(m == 'dask' or m.startswith(('dask.', 'distributed')) for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "False"


def test_unreachable_scheduler_is_an_input_error() -> None:
    pytest.importorskip("distributed")
    with pytest.raises(InputError, match="cannot reach the Dask scheduler"), \
            open_executor(1, "tcp://127.0.0.1:9"):
        pass


def test_local_dask_cluster_trains_the_same_database(tmp_path: Path, samples_dir: Path) -> None:
    distributed = pytest.importorskip("distributed", reason="needs the optional extra kinrec[dask]")
    dataset = samples_dir / "train"
    local = train_database(dataset, tmp_path / "local.h5", n_jobs=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        remote = train_database(dataset, tmp_path / "dask.h5", scheduler=cluster.scheduler_address)
    assert remote.views_added == local.views_added > 8
    assert remote.skipped == local.skipped
    _assert_same_database(tmp_path / "local.h5", tmp_path / "dask.h5")
