"""The real recogniser on small subsets of the real data: runs end to end, and report.json's summary
matches an independent recomputation from its own records."""

from __future__ import annotations

import json

import pytest
from test_runner_report import _same, recompute

from kinrec.evaluate.report import write_report
from kinrec.evaluate.runner import EvalOptions, evaluate_dataset
from kinrec.evaluate.splits import Split


def test_vfh_views_even_odd_subset(data_dir, tmp_path):
    views = tmp_path / "views"
    views.mkdir()
    for obj in sorted((data_dir / "vfh_views").iterdir())[:3]:
        (views / obj.name).symlink_to(obj)
    run = evaluate_dataset(views, options=EvalOptions(split=Split("even-odd")))
    report = write_report(run, tmp_path / "out", plots=False)
    s = report["summary"]
    n_views = [len(list((views / o).glob("*_nxyz.pcd"))) for o in report["models"]]
    assert s["n_gt"] == len(report["ground_truth"]) == sum(n // 2 for n in n_views)  # odd positions
    assert report["n_train_views"]["mean"] > s["n_gt"] - 3
    for key, value in recompute(json.loads((tmp_path / "out" / "report.json").read_text())).items():
        assert _same(s[key], value), key
    assert all(d["distance_m"] is not None and 0.5 < d["distance_m"] < 2 for d in report["detections"])


@pytest.mark.parametrize("gt_masks", [True, False])
def test_mosd_leave_one_scene_out_subset(data_dir, tmp_path, gt_masks):
    scenes = tmp_path / "learn"
    scenes.mkdir()
    for i in (0, 1, 5):  # toppas_box in 0 and 1, kelloggs in all three, toffifee in 5 only
        (scenes / f"learn{i}.pcd").symlink_to(data_dir / "mosd" / "learn" / f"learn{i}.pcd")
    options = EvalOptions(split=Split("leave-one-scene-out"), gt_masks=gt_masks,
                          groundtruth=data_dir / "mosd" / "groundtruth_learn.json")
    run = evaluate_dataset(scenes, options=options)
    report = write_report(run, tmp_path / "out", plots=False)
    assert run.n_folds == 3 and report["segmentation"]["n_gt"] == 6
    unknown = {(g["scene"], g["name"]) for g in report["ground_truth"] if not g["known"]}
    assert unknown == {("learn5", "toffifee_box")}  # seen in no other scene of the subset
    if gt_masks:
        assert report["segmentation"]["f1"] == 1.0
    for key, value in recompute(report).items():
        assert _same(report["summary"][key], value), key
