"""Pose hypotheses of one object (recognize/alignment.py): ICP recovers a known rigid motion, the
symmetric inlier score counts what it says, CRH rolls find a roll about the camera axis."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from kinrec.features import crh, roll_transform
from kinrec.geometry import transform_points
from kinrec.io import read_pcd
from kinrec.recognize.alignment import _pcd, coarse_poses, icp, score_fit, subsample


@pytest.fixture(scope="module")
def bunny(exactness_dirs) -> tuple[np.ndarray, np.ndarray]:
    """PCL's bun0.pcd (397 points, about 15 cm, with normals), in tests/data in every clone."""
    frame = read_pcd(exactness_dirs[0] / "pcl_samples" / "bun0.pcd", drop_nan=True)
    return frame.points.astype(np.float64) + [0.0, 0.0, 0.8], frame.normals.astype(np.float64)


def rigid(rotvec_deg: tuple[float, float, float], shift: tuple[float, float, float]) -> np.ndarray:
    T = np.eye(4)  # noqa: N806
    T[:3, :3] = Rotation.from_rotvec(rotvec_deg, degrees=True).as_matrix()
    T[:3, 3] = shift
    return T


def rotation_error_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(Rotation.from_matrix(a[:3, :3].T @ b[:3, :3]).magnitude()))


@pytest.mark.parametrize("rotvec, shift", [((4.0, -6.0, 3.0), (0.01, -0.005, 0.008)),
                                            ((0.0, 0.0, 9.0), (-0.012, 0.0, 0.0))])
def test_icp_recovers_a_known_rigid_motion(bunny, rotvec, shift):
    model, _ = bunny
    c = model.mean(axis=0)
    # the motion about the bunny's own centre, as a real pose error would be
    truth = rigid((0, 0, 0), c) @ rigid(rotvec, shift) @ rigid((0, 0, 0), -c)
    scene = transform_points(truth, model)
    pose = icp(model, _pcd(scene), np.eye(4), max_correspondence=0.05, iterations=100)
    assert rotation_error_deg(pose, truth) < 0.05
    np.testing.assert_allclose(transform_points(pose, model), scene, atol=1e-4)
    fit = score_fit(pose, model, scene, cKDTree(scene), eps=1e-3)
    assert fit.model_inliers == fit.scene_inliers == fit.score == 1.0 and fit.rmse < 1e-4
    # the start (identity) was a much worse fit: the score measures the alignment
    start = score_fit(np.eye(4), model, scene, cKDTree(scene), eps=1e-3)
    assert start.score < 0.5 and start.rmse > fit.rmse


def test_score_counts_inliers_on_each_side(bunny):
    model, _ = bunny
    pose = rigid((10.0, 0.0, 0.0), (0.0, 0.02, 0.0))
    moved = transform_points(pose, model)
    keep = moved[:, 0] < np.median(moved[:, 0])  # the scene sees half the object ...
    clutter = moved[keep][:40] + [0.5, 0.0, 0.0]  # ... and 40 points of something else, 50 cm away
    scene = np.vstack([moved[keep], clutter])
    fit = score_fit(pose, model, scene, cKDTree(scene), eps=1e-6)  # exact matches only
    assert fit.model_inliers == pytest.approx(keep.mean())
    assert fit.scene_inliers == pytest.approx(keep.sum() / len(scene))
    assert fit.score == pytest.approx(np.sqrt(fit.model_inliers * fit.scene_inliers))
    assert fit.rmse == pytest.approx(0.0, abs=1e-6)
    nothing = score_fit(rigid((0, 0, 0), (1.0, 0, 0)), model, scene, cKDTree(scene), eps=0.01)
    assert nothing.model_inliers == nothing.score == 0.0 and nothing.rmse == 0.01  # eps when none


def test_coarse_poses_find_a_roll_about_the_camera_axis(bunny):
    model, normals = bunny
    c = model.mean(axis=0)
    roll = np.radians(70.0)
    truth = roll_transform(c, c, roll)  # a roll about the viewing ray through the centroid
    scene = transform_points(truth, model)
    scene_normals = normals @ truth[:3, :3].T
    poses = coarse_poses(subsample(model, 200), c, crh(model, normals, centroid=c), c,
                         crh(scene, scene_normals, centroid=c), cKDTree(scene), n_rolls=4, eps=0.005)
    fractions = [f for f, _ in poses]
    assert fractions == sorted(fractions, reverse=True)
    best_fraction, best = poses[0]
    assert rotation_error_deg(best, truth) < 4.0  # one CRH bin
    assert best_fraction > 0.5
    no_roll = cKDTree(scene).query(subsample(model, 200), distance_upper_bound=0.005)[0]
    assert best_fraction > np.isfinite(no_roll).mean()  # better than not rolling at all


def test_subsample_is_even_and_deterministic():
    points = np.arange(30.0).reshape(10, 3)
    assert subsample(points, 20) is points
    picked = subsample(points, 4)
    np.testing.assert_array_equal(picked[:, 0], [0.0, 9.0, 18.0, 27.0])  # rows 0, 3, 6, 9
    np.testing.assert_array_equal(subsample(points, 4), picked)
