"""Scoring one frame: records, pose errors, and the BOP pose CSV."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from kinrec.evaluate.report import write_report
from kinrec.evaluate.runner import EvaluationRun
from kinrec.evaluate.scoring import score_frame
from kinrec.io.groundtruth import GTObject, ObjectAnnotation
from kinrec.recognize.detection import Detection, Hypothesis


def _gt(name: str, idx: np.ndarray, pose: np.ndarray | None = None, listed_unknown: bool = False) -> GTObject:
    return GTObject(name=name, category="box", color="", visibility="full", support="table", indices=idx,
                    mask=None, bbox=None, centroid=np.array([0.0, 0.0, 1.0]), pose=pose,
                    listed_unknown=listed_unknown, annotation=ObjectAnnotation(name=name))


def _pose(deg: float, t: tuple[float, float, float]) -> np.ndarray:
    a = np.radians(deg)
    p = np.eye(4)
    p[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    p[:3, 3] = t
    return p


def test_records_pose_errors_and_bop_csv(tmp_path):
    truths = [_gt("box", np.arange(0, 10), _pose(0, (0, 0, 1))), _gt("can", np.arange(20, 30)),
              _gt("odd", np.arange(40, 50), listed_unknown=True)]
    dets = [Detection(0, "box", distance=12.0, confidence=0.9, pose=_pose(10, (0.01, 0, 1)),
                      centroid=np.array([0, 0, 0.8]), indices=np.arange(1, 10)),
            Detection(1, "unknown", distance=80.0, confidence=0.1, indices=np.arange(20, 30),
                      hypotheses=[Hypothesis("can", "", "", 3, 80.0)]),
            Detection(2, "box", distance=30.0, confidence=0.5, indices=np.arange(40, 48),
                      centroid=np.array([0.3, 0.4, 0.0])),
            Detection(3, "can", distance=20.0, confidence=0.7, indices=np.arange(60, 70))]
    points = np.zeros((100, 3), np.float32)
    points[60:70] = [0, 0, 2.0]
    d_rec, t_rec = score_frame("s0", dets, truths, {"box", "can"}, points=points)
    assert [d.truth for d in d_rec] == ["box", "can", "odd", None]
    assert [d.correct for d in d_rec] == [True, False, False, False]
    assert d_rec[1].candidate == "can" and d_rec[1].candidate_correct
    assert d_rec[0].rotation_error_deg == pytest.approx(10.0)
    assert d_rec[0].translation_error_m == pytest.approx(0.01)
    assert d_rec[0].iou == pytest.approx(0.9) and d_rec[2].truth_known is False
    assert d_rec[2].distance_m == pytest.approx(0.5)
    assert d_rec[3].distance_m == pytest.approx(2.0)  # no centroid: from the frame's points
    assert [t.detection for t in t_rec] == [0, 1, 2] and [t.known for t in t_rec] == [True, True, False]
    run = EvaluationRun(kind="scenes", dataset=tmp_path, method="vfh", split=None, groundtruth=None,
                        detections=d_rec, truths=t_rec, frame_ms=[{"total": 500.0}], n_frames=1,
                        model_names=["box", "can"])
    report = write_report(run, tmp_path / "out", plots=False)
    assert report["poses"]["n"] == 1 and report["poses"]["rotation_error_deg"]["mean"] == pytest.approx(10.0)
    rows = list(csv.DictReader((tmp_path / "out" / "poses_bop.csv").open()))
    assert len(rows) == 1  # only named detections with a pose
    assert rows[0]["obj_id"] == "1" and rows[0]["time"] == "0.5000"
    r = np.array(rows[0]["R"].split(), float).reshape(3, 3)
    np.testing.assert_allclose(r, _pose(10, (0, 0, 0))[:3, :3], atol=1e-6)
    np.testing.assert_allclose(np.array(rows[0]["t"].split(), float), [10.0, 0, 1000.0])
    idn = report["identity"]
    assert (idn["tp"], idn["fp"], idn["fn"]) == (1, 2, 1)
    assert idn["fp_breakdown"] == {"unmatched": 1, "on_known_object": 0, "on_unknown_object": 1}
