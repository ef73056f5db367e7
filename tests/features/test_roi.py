"""An object's region of interest in the RGB image: pixel masks from points, boxes and crops."""

from __future__ import annotations

import numpy as np
from image_views import milk_view

from kinrec.features._roi import crop_roi, mask_box, pixels_mask, project_mask
from kinrec.frame import Intrinsics


def test_projected_points_land_on_their_own_pixels():
    # The organised scene's points project back onto the pixels they came from (Kinect v1 intrinsics).
    view = milk_view()
    uv = Intrinsics().project(view.points)
    assert np.abs(uv - np.rint(uv)).max() < 1e-3
    u, v = np.rint(uv).astype(int).T
    assert np.array_equal(view.grid[v, u], view.points)
    assert view.mask.sum() == len(view.points)


def test_project_mask_of_an_unorganised_object():
    view = milk_view()
    exact = pixels_mask(Intrinsics().project(view.points), view.mask.shape)
    assert np.array_equal(exact, view.mask)
    # A sparse (voxel-like) subset still covers the object once the gaps are closed.
    sparse = view.points[::4]
    closed = project_mask(sparse, Intrinsics(), close_px=5)
    assert (closed & view.mask).sum() >= 0.95 * view.mask.sum()
    assert (closed & ~view.mask).sum() <= 0.05 * view.mask.sum()
    # points behind the camera, NaN and outside the image are dropped
    odd = np.array([[0, 0, -1], [np.nan, 0, 1], [10, 0, 1], [0, 0, 1]], np.float32)
    m = project_mask(odd, Intrinsics(), close_px=0)
    assert m.sum() == 1 and m[240, 320]  # (319.5, 239.5) rounds to even: (320, 240)
    small = Intrinsics().scaled(320, 240)
    assert project_mask(view.points, small).shape == (240, 320)


def test_box_and_crop():
    mask = np.zeros((50, 60), bool)
    mask[10:20, 30:45] = True
    rows, cols = mask_box(mask)
    assert (rows.start, rows.stop, cols.start, cols.stop) == (10, 20, 30, 45)
    rows, cols = mask_box(mask, pad=40)
    assert (rows.start, rows.stop, cols.start, cols.stop) == (0, 50, 0, 60)
    assert mask_box(np.zeros((5, 5), bool)) is None
    image = np.arange(50 * 60 * 3, dtype=np.uint32).reshape(50, 60, 3)
    roi, roi_mask, (u0, v0) = crop_roi(image, mask, pad=2)
    assert roi.shape == (14, 19, 3) and roi_mask.sum() == mask.sum() and (u0, v0) == (28, 8)
    assert np.array_equal(roi[2, 2], image[10, 30])
    empty, empty_mask, origin = crop_roi(image, np.zeros((50, 60), bool))
    assert empty.size == 0 and empty_mask.size == 0 and origin == (0, 0)
