"""Pose errors through evaluation (kinrec.evaluate.pose): model points from posed views, the model pose
of a detection, ADD-S / ADD of perfect and shifted poses, and ``kinrec evaluate --json`` on rendered
scenes reporting pose recall (and nothing when the ground truth has no poses)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kinrec.cli.main import main
from kinrec.evaluate.pose import (
    ObjectModel,
    estimated_model_pose,
    object_models,
    pose_error,
    truth_pose,
)
from kinrec.evaluate.pose_error import diameter
from kinrec.frame import Intrinsics
from kinrec.geometry import rigid_inverse, transform_points
from kinrec.io import read_pcd
from kinrec.io.groundtruth import gt_objects, load_groundtruth
from kinrec.recognize.detection import Detection, Hypothesis
from kinrec.render.models import parametric_model
from kinrec.render.scenes import render_scenes

SMALL = Intrinsics().scaled(320, 240)


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """Three noisy low-clutter scenes of box, can and mug at 320 x 240: (folder, ground truth)."""
    out = tmp_path_factory.mktemp("pose_scenes")
    gt_path = render_scenes([parametric_model(n) for n in ("box", "can", "mug")], out, count=3, seed=3,
                            intrinsics=SMALL)
    return out, gt_path


def _views(rendered):  # noqa: ANN001, ANN202 - each annotated object's points as a posed training view
    out, gt_path = rendered
    gt = load_groundtruth(gt_path)
    names, clouds, poses = [], [], []
    for stem, scene in gt.scenes.items():
        frame = read_pcd(out / f"{stem}.pcd")
        for obj in gt_objects(frame, scene):
            names.append(obj.name)
            clouds.append(frame.points[obj.indices])
            poses.append(truth_pose(obj))
    return names, clouds, poses


def test_model_points_from_posed_views_lie_on_the_mesh_and_give_its_diameter(rendered):
    names, clouds, poses = _views(rendered)
    models = object_models(names, clouds, poses)
    assert sorted(models) == ["box", "can", "mug"]
    for name, model in models.items():
        mesh = parametric_model(name)
        # Seen from 20-50 degrees down, the views cover most of the object: the diameter is the mesh's
        # to a few cm (noise and mixed pixels widen it a little; the unseen underside narrows it).
        assert model.diameter == pytest.approx(diameter(mesh.vertices), abs=0.03), name
        assert model.n_views == 3 and len(model.points) <= 2000
    # An unposed view (None or NaN) contributes nothing.
    nan = np.full((4, 4), np.nan)
    assert object_models(["box", "can"], clouds[:2], [None, nan]) == {}


def test_perfect_pose_has_zero_error_and_a_shift_adds_itself(rendered):
    names, clouds, poses = _views(rendered)
    model = object_models(names, clouds, poses)["box"]
    gt = poses[names.index("box")]
    perfect = pose_error(gt, gt, model)
    assert perfect.adds_m == 0.0 and perfect.add_m == 0.0 and perfect.correct
    shift = np.eye(4)
    shift[:3, 3] = [0.03, 0.0, 0.0]
    moved = pose_error(shift @ gt, gt, model)
    assert moved.add_m == pytest.approx(0.03, abs=1e-9)  # every point moves by the shift
    assert 0.0 < moved.adds_m <= 0.03 + 1e-9  # the nearest point may be nearer than its own copy
    far = np.eye(4)
    far[:3, 3] = [0.5 * model.diameter, 0.0, 0.0]
    assert not pose_error(far @ gt, gt, model).correct
    # BOP's MSSD is the largest point distance (the shift again); MSPD that shift in pixels, as far
    # as the farthest-projecting point moves (between f * 3 cm / z_max and f * 3 cm / z_min).
    k = np.array([[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]])
    bop = pose_error(shift @ gt, gt, model, camera_k=k)
    assert bop.mssd_m == pytest.approx(0.03, abs=1e-9) and perfect.mspd_px is None
    z = (model.points @ gt[:3, :3].T + gt[:3, 3])[:, 2]
    assert 525.0 * 0.03 / z.max() - 1e-6 <= bop.mspd_px <= 525.0 * 0.03 / z.min() + 1e-6
    assert pose_error(gt, gt, model, camera_k=k).mspd_px == 0.0


def test_estimated_model_pose_composes_the_detection_and_its_view_pose():
    rng = np.random.default_rng(0)
    import cv2

    def rigid() -> np.ndarray:
        t = np.eye(4)
        t[:3, :3] = cv2.Rodrigues(rng.uniform(-np.pi, np.pi, 3))[0]
        t[:3, 3] = rng.uniform(-1, 1, 3)
        return t

    view_pose, gt = rigid(), rigid()  # model -> view camera; model -> scene camera
    det_pose = gt @ rigid_inverse(view_pose)  # the view's cloud moved exactly onto the object
    view_poses = np.stack([np.full((4, 4), np.nan), view_pose])
    det = Detection(index=0, name="box", pose=det_pose,
                    hypotheses=[Hypothesis("box", "", "", 0, 1.0, pose=rigid()),  # another view's
                                Hypothesis("box", "", "", 1, 2.0, pose=det_pose)])
    est = estimated_model_pose(det, view_poses)
    assert est is not None and np.allclose(est, gt)
    pts = rng.uniform(-0.1, 0.1, (50, 3))
    assert np.allclose(transform_points(est, pts), transform_points(gt, pts))
    det.hypotheses[1].view_id = 0  # its view has no pose: no estimate
    assert estimated_model_pose(det, view_poses) is None
    assert estimated_model_pose(Detection(index=0, name="box"), view_poses) is None
    assert isinstance(ObjectModel(np.zeros((1, 3)), 0.1, 1).diameter, float)


def test_truth_pose_reads_bop_keys(rendered):
    _, gt_path = rendered
    gt = load_groundtruth(gt_path)
    ann = gt.scenes["scene_000"].objects[0]
    assert ann.pose is not None and "cam_R_m2c" in ann.extra

    class Bop:  # an annotation with only the BOP keys (cam_t_m2c in mm)
        pose = None
        annotation = ann

    assert np.allclose(truth_pose(Bop()), ann.pose, atol=1e-6)


def test_evaluate_json_reports_pose_recall_on_rendered_scenes(tmp_path, capsys):
    # 640 x 480 (at 320 x 240 two training views per object and fold are too sparse for vfh's ICP)
    out = tmp_path / "scenes"
    gt_path = render_scenes([parametric_model(n) for n in ("box", "can", "mug")], out, count=4, seed=1)
    argv = ["evaluate", str(out), "--split", "loso", "--method", "vfh", "--json", "--no-plots", "-j", "1"]
    assert main([*argv, "--out", str(tmp_path / "ev")]) == 0
    s = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["summary"]
    assert s["tp"] >= 5 and s["pose_recall"] >= 0.8, s
    report = json.loads((tmp_path / "ev" / "report.json").read_text())
    pr = report["pose_recall"]
    assert pr["n"] == s["tp"] and pr["n"] >= pr["n_estimated"] >= pr["correct"] > 0
    assert 0.0 < pr["ar_mssd"] <= 1.0 and 0.0 < pr["ar_mspd"] <= 1.0 and s["ar_mssd"] == pr["ar_mssd"]
    named = [d for d in report["detections"] if d["correct"]]
    assert all(d["diameter_m"] > 0.1 for d in named)
    assert "Pose recall" in (tmp_path / "ev" / "report.md").read_text()

    # The same scenes without poses in the ground truth: no pose figures, nothing else changes.
    gt = json.loads(gt_path.read_text())
    for scene in gt["scenes"].values():
        for obj in scene["objects"]:
            for key in ("pose", "cam_R_m2c", "cam_t_m2c"):
                obj.pop(key, None)
    bare = tmp_path / "groundtruth_bare.json"
    bare.write_text(json.dumps(gt))
    assert main([*argv, "--groundtruth", str(bare), "--out", str(tmp_path / "ev2")]) == 0
    s2 = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["summary"]
    assert "pose_recall" not in s2 and s2["tp"] == s["tp"]
    assert json.loads((tmp_path / "ev2" / "report.json").read_text())["pose_recall"] is None
