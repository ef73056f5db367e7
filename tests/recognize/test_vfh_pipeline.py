"""The vfh pipeline (recognize/vfh.py) on real views: names, poses, roll recovery, unknown objects."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinrec.frame import Frame
from kinrec.geometry import transform_points
from kinrec.io import load_frame
from kinrec.recognize import make_recognizer
from kinrec.recognize.training import ViewJob, build_models, describe_jobs

OBJECTS = ("000.580.67", "100.919.00", "201.327.78")


def _object_views(folder: Path) -> list[Path]:
    """The views of the folder's own object: those whose centroid is near the median one (the other
    clusters in these folders are other objects on the table)."""
    views = sorted(folder.glob("*_nxyz.pcd"))
    cents = np.array([load_frame(v, drop_nan=True).points.mean(axis=0) for v in views])
    med = np.median(cents, axis=0)
    return [v for v, c in zip(views, cents) if np.linalg.norm(c - med) < 0.05]


@pytest.fixture(scope="module")
def views(data_dir: Path) -> dict[str, list[Path]]:
    return {o: _object_views(data_dir / "vfh_views" / o) for o in OBJECTS}


@pytest.fixture(scope="module")
def models(views: dict[str, list[Path]]):
    jobs = [ViewJob(o, o, "", v) for o, vs in views.items() for v in vs[0::2]]
    return build_models(describe_jobs(jobs).records)


def test_names_held_out_views(views, models) -> None:
    rec = make_recognizer("vfh", models)
    for obj, vs in views.items():
        for v in vs[1::2][:2]:
            det = rec.recognize(load_frame(v), segment=False).detections[0]
            assert det.name == obj, (v.name, det.name)
            assert 0.5 < det.confidence <= 1.0
            assert det.pose is not None and det.pose.shape == (4, 4)
            np.testing.assert_allclose(det.pose[:3, :3] @ det.pose[:3, :3].T, np.eye(3), atol=1e-6)


def _roll(points: np.ndarray, angle: float) -> np.ndarray:
    c = points.astype(np.float64).mean(axis=0)
    axis = c / np.linalg.norm(c)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    r = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
    return (points @ r.T).astype(np.float32)


def test_rolled_view_recovers_the_roll(views, models) -> None:
    """A training view rolled about the line of sight by 60 deg is still named, and its pose puts
    the model view onto the rolled points."""
    obj = OBJECTS[0]
    frame = load_frame(views[obj][0], drop_nan=True)
    rolled = _roll(frame.points, np.radians(60))
    rec = make_recognizer("vfh", models)
    det = rec.recognize(Frame(points=rolled), segment=False).detections[0]
    assert det.name == obj
    view = next(h for h in det.hypotheses if h.name == obj and h.pose is not None)
    moved = transform_points(view.pose, models.cloud(view.view_id))
    from scipy.spatial import cKDTree

    d, _ = cKDTree(rolled).query(moved)
    assert np.median(d) < 0.005


def test_unknown_object_scores_below_known(views, models, data_dir: Path) -> None:
    rec = make_recognizer("vfh", models)
    known = rec.recognize(load_frame(views[OBJECTS[1]][1]), segment=False).detections[0]
    other = _object_views(data_dir / "vfh_views" / "401.431.44")[1]  # a tall bottle, not trained
    unknown = rec.recognize(load_frame(other), segment=False).detections[0]
    assert unknown.confidence < known.confidence


# --- the same checks on the samples (three views each of three objects of the same PCL data) ----------

SAMPLE_OBJECTS = ("vfh_100.919.00", "vfh_200.921.07", "vfh_401.431.44")


@pytest.fixture(scope="module")
def sample_views(samples_dir: Path) -> dict[str, list[Path]]:
    return {o: sorted((samples_dir / "train" / o).glob("*.pcd")) for o in SAMPLE_OBJECTS}


@pytest.mark.parametrize("unknown", SAMPLE_OBJECTS)
def test_samples_leave_one_object_out(sample_views, unknown) -> None:
    """Trained on views 0 and 2 of two objects: view 1 of each is named, with a rigid pose; the third
    object is unknown and less confident than every known one."""
    known = [o for o in SAMPLE_OBJECTS if o != unknown]
    models = build_models(describe_jobs([ViewJob(o, o, "", v) for o in known
                                         for v in sample_views[o][0::2]]).records)
    assert {"vfh_accept", "vfh_reject", "vfh_unknown"} <= set(models.stats)
    rec = make_recognizer("vfh", models)
    confidences = []
    for obj in known:
        det = rec.recognize(load_frame(sample_views[obj][1]), segment=False).detections[0]
        assert det.name == obj and det.category == obj
        assert det.pose is not None
        np.testing.assert_allclose(det.pose[:3, :3] @ det.pose[:3, :3].T, np.eye(3), atol=1e-6)
        confidences.append(det.confidence)
    stranger = rec.recognize(load_frame(sample_views[unknown][1]), segment=False).detections[0]
    assert stranger.name == "unknown" and stranger.confidence < min(confidences)


def test_samples_rolled_view_recovers_the_roll(sample_views) -> None:
    obj = SAMPLE_OBJECTS[0]
    models = build_models(describe_jobs([ViewJob(o, o, "", v) for o in SAMPLE_OBJECTS
                                         for v in sample_views[o]]).records)
    rolled = _roll(load_frame(sample_views[obj][0], drop_nan=True).points, np.radians(60))
    det = make_recognizer("vfh", models).recognize(Frame(points=rolled), segment=False).detections[0]
    assert det.name == obj
    view = next(h for h in det.hypotheses if h.name == obj and h.pose is not None)
    from scipy.spatial import cKDTree

    d, _ = cKDTree(rolled).query(transform_points(view.pose, models.cloud(view.view_id)))
    assert np.median(d) < 0.005
