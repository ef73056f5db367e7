"""SIFT / ORB keypoints inside an object's mask, ratio-test matching and RANSAC homography inliers."""

from __future__ import annotations

import numpy as np
import pytest
from image_views import mask_center, milk_view, rotate

from kinrec.features._keypoints import (
    descriptor_shape,
    detect_keypoints,
    homography_inliers,
    ratio_matches,
)

KINDS = ["sift", "orb"]


@pytest.mark.parametrize("kind", KINDS)
def test_keypoints_lie_inside_the_mask(kind):
    view = milk_view()
    xy, desc = detect_keypoints(view.gray, view.mask, kind)
    size, dtype = descriptor_shape(kind)
    assert len(xy) >= 30 and xy.dtype == np.float32 and desc.shape == (len(xy), size) and desc.dtype == dtype
    u, v = np.rint(xy).astype(int).T
    assert view.mask[v.clip(0, 479), u.clip(0, 639)].mean() > 0.97  # sub-pixel positions round out at the rim
    xy0, d0 = detect_keypoints(view.gray, np.zeros_like(view.mask), kind)
    assert xy0.shape == (0, 2) and d0.shape == (0, size)


@pytest.mark.parametrize("kind", KINDS)
def test_object_matches_itself_rotated_and_scaled_not_the_carpet(kind):
    # The carton rotated by 20 degrees and shrunk to 80 % (as seen from farther away) is matched by
    # many RANSAC inliers; a patch of the carpet beside it gets none.
    view = milk_view()
    c = mask_center(view.mask)
    gray2, mask2 = rotate(view.gray, 20, center=c, scale=0.8), rotate(view.mask, 20, center=c, scale=0.8,
                                                                      nearest=True)
    q_xy, q_desc = detect_keypoints(gray2, mask2, kind)
    v_xy, v_desc = detect_keypoints(view.gray, view.mask, kind)
    good = ratio_matches(q_desc, v_desc, kind)
    assert good.shape[1] == 2 and len(good) >= 15 and len(good) <= len(q_desc)
    inliers = homography_inliers(q_xy, v_xy, good)
    assert inliers >= 15 and inliers <= len(good)
    carpet = np.zeros_like(view.mask)
    carpet[300:420, 250:400] = True
    c_xy, c_desc = detect_keypoints(view.gray, carpet, kind)
    assert homography_inliers(q_xy, c_xy, ratio_matches(q_desc, c_desc, kind)) < inliers / 3


def test_ratio_test_and_minimum_matches():
    view = milk_view()
    xy, desc = detect_keypoints(view.gray, view.mask, "orb")
    # Against itself every descriptor's nearest is itself at distance 0: all pass a ratio test,
    # except for exact duplicates (d1 = d2 = 0).
    own = ratio_matches(desc, desc, "orb")
    assert len(own) >= 0.9 * len(desc) and (own[:, 0] == own[:, 1]).all()
    assert len(ratio_matches(desc, desc, "orb", ratio=0.0)) == 0
    assert ratio_matches(desc[:1], desc, "orb").shape == (0, 2)
    # Too few good matches (or fewer than a homography's 4) give no confidence.
    assert homography_inliers(xy, xy, own[:9], min_matches=10) == 0
    assert homography_inliers(xy, xy, own[:3], min_matches=0) == 0
    assert homography_inliers(xy, xy, own) == len(own)
    with pytest.raises(ValueError):
        detect_keypoints(view.gray, view.mask, "surf")
