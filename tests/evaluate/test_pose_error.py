"""Pose metrics against hand-computed cases, and the invariances they must have."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.evaluate import pose_error as P


def _rot_z(angle: float, t=(0.0, 0.0, 0.0)) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    out = np.eye(4)
    out[:2, :2] = [[c, -s], [s, c]]
    out[:3, 3] = t
    return out


def _random_pose(rng: np.random.Generator) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    out = np.eye(4)
    out[:3, :3] = q
    out[:3, 3] = rng.uniform(-0.5, 0.5, 3) + [0, 0, 1.0]
    return out


CUBE = np.array([[x, y, z] for x in (-0.05, 0.05) for y in (-0.05, 0.05) for z in (-0.05, 0.05)])


def test_translation_offset_hand_case():
    gt = np.eye(4)
    est = np.eye(4)
    est[:3, 3] = [0.003, 0.004, 0.0]  # every point moves 5 mm
    assert P.add(est, gt, CUBE) == pytest.approx(0.005)
    assert P.mssd(est, gt, CUBE) == pytest.approx(0.005)
    assert P.adds(est, gt, CUBE) == pytest.approx(0.005)


def test_symmetric_rotation_adds_zero_add_not():
    gt = _rot_z(0.0, (0, 0, 1.0))
    est = _rot_z(np.pi / 2, (0, 0, 1.0))  # a cube turned by 90 degrees looks the same
    assert P.adds(est, gt, CUBE) == pytest.approx(0.0, abs=1e-12)
    assert P.add(est, gt, CUBE) > 0.05
    syms = np.array([_rot_z(a) for a in (0, np.pi / 2, np.pi, 3 * np.pi / 2)])
    assert P.mssd(est, gt, CUBE) > 0.05
    assert P.mssd(est, gt, CUBE, syms) == pytest.approx(0.0, abs=1e-12)
    k = np.array([[525.0, 0, 319.5], [0, 525.0, 239.5], [0, 0, 1]])
    assert P.mspd(est, gt, CUBE, k, syms) == pytest.approx(0.0, abs=1e-9)
    assert P.mspd(est, gt, CUBE, k) > 10


def test_mspd_pixels_hand_case():
    k = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    gt = np.eye(4)
    gt[2, 3] = 1.0
    est = gt.copy()
    est[0, 3] += 0.01  # 1 cm sideways at 1 m = 5 px for every point at depth 1; more for nearer points
    pts = np.array([[0.0, 0.0, 0.0]])
    assert P.mspd(est, gt, pts, k) == pytest.approx(5.0)


def test_diameter_of_cube_and_recall():
    assert P.diameter(CUBE) == pytest.approx(np.sqrt(3) * 0.1)
    assert P.recall_at([0.001, 0.02, np.nan, 0.009], 0.1) == 0.5  # < 1 cm: two of four
    assert P.recall_at([], 0.1) == 0.0


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_metrics_invariant_to_a_common_camera_motion(seed):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-0.05, 0.05, (200, 3))
    gt, est, motion = _random_pose(rng), _random_pose(rng), _random_pose(rng)
    # moving the camera moves both poses: the 3D errors cannot change
    for metric in (P.add, P.adds, P.mssd):
        assert metric(motion @ est, motion @ gt, pts) == pytest.approx(metric(est, gt, pts), rel=1e-9, abs=1e-12)
    assert P.add(gt, gt, pts) == 0.0
    assert P.adds(est, gt, pts) <= P.add(est, gt, pts) + 1e-12  # the closest point is never farther
    assert P.add(est, gt, pts) <= P.mssd(est, gt, pts) + 1e-12  # a mean is at most the max
