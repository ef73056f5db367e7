"""Unorganised clouds back on their pixel grid: the pinhole fit, the z-buffer, and "auto" giving the same
objects for the organised and the unorganised version of one scene."""

from __future__ import annotations

import numpy as np
import pytest
from segment_synthetic import kinect_noise, render

from kinrec.frame import Frame, Intrinsics
from kinrec.segment import segment
from kinrec.segment.grid import fit_pinhole, organised_frame, project_to_grid

BOXES = [((-0.15, -0.05, 0), (-0.05, 0.05, 0.1)), ((0.05, -0.05, 0), (0.15, 0.06, 0.15)),
         ((-0.04, 0.1, 0), (0.04, 0.18, 0.08))]


def _shuffled_cloud(frame: Frame, seed: int = 3) -> tuple[Frame, np.ndarray]:
    """The frame's finite points in a random order, without image layout or intrinsics, and for each
    cloud point its index in the organised frame."""
    keep = np.flatnonzero(frame.finite_mask)
    keep = keep[np.random.default_rng(seed).permutation(len(keep))]
    return Frame(points=frame.points[keep], colors=frame.colors[keep]), keep


def test_pinhole_fit_recovers_a_scaled_kinect():
    frame, _ = render(BOXES, width=320, height=240)
    cloud, _ = _shuffled_cloud(frame)
    fitted = fit_pinhole(cloud.points)
    truth = frame.intrinsics
    assert fitted is not None
    assert fitted.fx == pytest.approx(truth.fx, rel=1e-4) and fitted.fy == pytest.approx(truth.fy, rel=1e-4)
    # The grid may start elsewhere, but every point lands on a whole pixel, in the same relative place.
    uv_fit, uv_true = fitted.project(cloud.points), truth.project(cloud.points)
    np.testing.assert_allclose(uv_fit - uv_fit.min(axis=0), uv_true - uv_true.min(axis=0), atol=0.01)


def test_pinhole_fit_refuses_points_not_from_a_grid():
    rng = np.random.default_rng(0)
    pts = rng.uniform([-0.5, -0.4, 0.6], [0.5, 0.4, 1.2], size=(5000, 3)).astype(np.float32)
    assert fit_pinhole(pts) is None
    assert project_to_grid(Frame(points=pts)) is None


def test_kinect_clouds_keep_their_own_pixels():
    frame, _ = render(BOXES, width=640, height=480)
    cloud, keep = _shuffled_cloud(frame)
    proj = project_to_grid(cloud)
    assert proj.source == "pinhole fit" and proj.intrinsics == Intrinsics()
    np.testing.assert_array_equal(proj.pixel, keep)


def test_kinect_defaults_win_with_a_few_points_off_the_grid():
    """The Kinect defaults are tried first and accepted while FIT_SHARE of the points sit on whole
    pixels: half a percent of points moved by a third of a pixel (resampling noise) keep the grid."""
    frame, _ = render(BOXES, width=640, height=480)
    cloud, keep = _shuffled_cloud(frame)
    pts = cloud.points.copy()
    moved = np.arange(0, len(pts), 200)  # 0.5 %
    pts[moved, 0] += (0.33 / 525.0) * pts[moved, 2]
    proj = project_to_grid(Frame(points=pts, colors=cloud.colors))
    assert proj.source == "pinhole fit" and proj.intrinsics == Intrinsics()
    still = np.setdiff1d(np.arange(len(pts)), moved)
    np.testing.assert_array_equal(proj.pixel[still], keep[still])


def test_zbuffer_keeps_the_nearest_point():
    intr = Intrinsics().scaled(64, 48)
    near, far = np.array([0.0, 0.0, 0.8]), np.array([0.0, 0.0, 0.9])
    frame = Frame(points=np.stack([far, near, far]).astype(np.float32), intrinsics=intr)
    proj = project_to_grid(frame)
    assert proj.source == "intrinsics"
    assert proj.pixel[1] >= 0 and (proj.pixel[[0, 2]] == -1).all()
    grid = organised_frame(frame, proj)
    assert grid.shape == (48, 64) and np.isfinite(grid.points[:, 0]).sum() == 1


@pytest.mark.parametrize("noisy", [False, True])
def test_unorganised_and_organised_give_the_same_objects(noisy):
    frame, _ = render(BOXES, width=640, height=480)
    if noisy:
        frame = kinect_noise(frame)
    organised = segment(frame, "auto")
    cloud, keep = _shuffled_cloud(frame)
    unorganised = segment(cloud, "auto")
    assert organised.path == "organised" and unorganised.path == "projected"
    assert unorganised.projection.source == "pinhole fit"
    assert len(unorganised.objects) == len(organised.objects) == 3
    for a, b in zip(organised.objects, unorganised.objects):
        np.testing.assert_array_equal(a.indices, np.sort(keep[b.indices]))  # point for point
        np.testing.assert_allclose(a.size, b.size, atol=1e-6)
    # The label image of the cloud, by projection, is the organised frame's.
    np.testing.assert_array_equal(unorganised.label_image(), organised.label_image(frame.shape))


def test_unorganised_without_a_grid_uses_the_plane_method():
    frame, _ = render(BOXES, width=320, height=240)
    cloud = frame.dropna()
    jitter = np.random.default_rng(1).normal(0, 2e-4, cloud.points.shape).astype(np.float32)
    cloud = Frame(points=cloud.points + jitter, colors=cloud.colors)  # resampled: off the pixel rays
    seg = segment(cloud, "auto")
    assert seg.path == "unorganised" and seg.projection is None and len(seg.objects) == 3
