"""evaluate --scheduler: the scene work on a local Dask cluster of 2 worker processes gives the same
report as in this process."""

from __future__ import annotations

import cloudpickle
import evaluate_fakes
import pytest
from evaluate_fakes import fake_recognition, make_scene_dataset
from test_runner_report import SCENES

from kinrec.evaluate.report import summarize
from kinrec.evaluate.runner import EvalOptions, evaluate_dataset
from kinrec.evaluate.splits import Split

distributed = pytest.importorskip("distributed", reason="needs the optional extra kinrec[dask]")


def test_leave_one_scene_out_on_a_local_cluster(tmp_path):
    # The fake recogniser lives in the tests, which the workers cannot import: send it by value.
    cloudpickle.register_pickle_by_value(evaluate_fakes)
    scenes = make_scene_dataset(tmp_path, SCENES)
    split = Split("leave-one-scene-out")
    here = summarize(evaluate_dataset(scenes, recognition=fake_recognition(), options=EvalOptions(split=split)))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        there = summarize(evaluate_dataset(scenes, recognition=fake_recognition(),
                                           options=EvalOptions(split=split, n_jobs=2,
                                                               scheduler=cluster.scheduler_address)))
    strip = (lambda recs: [{k: v for k, v in r.items() if k != "ms"} for r in recs])
    assert strip(there["detections"]) == strip(here["detections"])
    assert there["identity"] == here["identity"]
    assert there["ground_truth"] == here["ground_truth"]
