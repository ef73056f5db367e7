"""SIFT / ORB keypoints inside an object's mask, ratio-test matching and RANSAC homography inliers."""

from __future__ import annotations

import numpy as np
import pytest
from image_views import mask_center, milk_view, rotate

from kinrec.features import (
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


def test_index_ratio_test_looks_past_other_views_of_the_same_object():
    from kinrec.features import index_matches, keypoint_index, ratio_matches

    rng = np.random.default_rng(1)
    a = rng.random((60, 128)).astype(np.float32)
    xy = rng.random((60, 2)).astype(np.float32) * 100
    other = rng.random((60, 128)).astype(np.float32)
    views = [(xy, a), (xy, a + 0.001 * rng.random((60, 128)).astype(np.float32)), (xy, other)]
    index = keypoint_index(views, np.array([0, 0, 1]), "sift")
    query = a + 0.01 * rng.random((60, 128)).astype(np.float32)
    m = index_matches(index, query)
    # every query descriptor finds its own keypoint in a view of object 0 ...
    assert len(m) == 60 and set(m[:, 1]) <= {0, 1} and np.array_equal(np.sort(m[:, 0]), np.arange(60))
    assert (m[:, 2] == m[:, 0]).all()
    # ... where a ratio test over the stacked views would reject nearly all (two near-copies)
    stacked = np.concatenate([a, views[1][1], other])
    assert len(ratio_matches(query, stacked, "sift")) < 10
    # an object of its own elsewhere: the query matched to the other object's view gives nothing
    assert len(index_matches(keypoint_index(views[2:], np.array([1]), "sift"), query)) == 0


def test_orb_index_finds_the_same_view():
    from kinrec.features import index_matches, keypoint_index

    view = milk_view()
    xy, desc = detect_keypoints(view.gray, view.mask, "orb")
    rng = np.random.default_rng(2)
    noise = rng.integers(0, 256, (400, 32), dtype=np.uint8)
    index = keypoint_index([(xy, desc), (rng.random((400, 2)).astype(np.float32), noise)], np.array([0, 1]), "orb")
    m = index_matches(index, desc)
    assert len(m) > 0.8 * len(desc) and (m[:, 1] == 0).all() and (m[:, 2] == m[:, 0]).all()


_NEIGHBOURS_SCRIPT = """
import sys
import numpy as np
kind, how = sys.argv[1], sys.argv[2]
rng = np.random.default_rng(5)
if kind == "orb":
    base = rng.integers(0, 256, (300, 32), dtype=np.uint8)
    flip = rng.integers(0, 2, (3000, 32), dtype=np.uint8) << rng.integers(0, 8, (3000, 32), dtype=np.uint8)
    train = np.repeat(base, 10, axis=0) ^ (flip * (rng.random((3000, 32)) < 0.1))
    query = base[:200] ^ (flip[:200] * (rng.random((200, 32)) < 0.1))
else:
    base = rng.random((300, 128)).astype(np.float32)
    train = np.repeat(base, 10, axis=0) + 0.05 * rng.random((3000, 128)).astype(np.float32)
    query = base[:200] + 0.05 * rng.random((200, 128)).astype(np.float32)
train, query = np.ascontiguousarray(train), np.ascontiguousarray(query)
if how == "matcher":  # what kinrec's index did before: the matcher, one DMatch per neighbour
    import cv2
    from kinrec.features._keypoints import LSH
    params = dict(LSH) if kind == "orb" else {"algorithm": 1, "trees": 5}
    matcher = cv2.FlannBasedMatcher(params, {"checks": 50})
    matcher.add([train])
    matcher.train()
    rows = [[(m.trainIdx, m.distance) for m in row] for row in matcher.knnMatch(query, k=8)]
else:
    from kinrec.features import keypoint_index
    from kinrec.features._keypoints import _SEARCH
    index = keypoint_index([(np.zeros((len(train), 2), np.float32), train)], np.zeros(1, int), kind)
    idx, dist = index.matcher.knnSearch(query, 8, params=dict(_SEARCH))
    dist = np.sqrt(dist, dtype=np.float32) if kind == "sift" else dist
    rows = [[(int(i), float(d)) for i, d in zip(ri, rd) if i >= 0] for ri, rd in zip(idx, dist)]
print(repr(rows))
"""


@pytest.mark.parametrize("kind", KINDS)
def test_the_database_index_finds_the_neighbours_and_distances_of_opencvs_matcher(kind, tmp_path):
    """``keypoint_index`` searches FLANN directly (arrays, not one DMatch per neighbour): the same
    index with the same parameters. FLANN's trees and hash tables are randomised by the C library's
    generator, so each side builds its index first thing in a fresh process (same seed)."""
    import subprocess
    import sys

    script = tmp_path / "neighbours.py"
    script.write_text(_NEIGHBOURS_SCRIPT)
    out = [subprocess.run([sys.executable, str(script), kind, how], capture_output=True, text=True, check=True,
                          timeout=120).stdout for how in ("matcher", "index")]
    assert out[0] == out[1]
    assert out[0].count("(") > 200 * 4  # neighbours were found (not two empty lists)


@pytest.mark.parametrize("kind", KINDS)
def test_a_database_index_does_not_depend_on_what_used_opencvs_rng_before(kind):
    """FLANN draws the LSH tables' bits (ORB) and the kd-trees' shuffles (SIFT) from OpenCV's thread
    RNG: an index built after other draws (segmentation's k-means, an earlier index) found other
    neighbours, and so other matches, until the build was seeded."""
    import cv2

    from kinrec.features._keypoints import _SEARCH, index_matches, keypoint_index

    rng = np.random.default_rng(3)
    size, dtype = descriptor_shape(kind)

    def descriptors(n):
        return (rng.integers(0, 256, (n, size)) if kind == "orb" else rng.random((n, size))).astype(dtype)

    views = [(rng.random((250, 2)).astype(np.float32) * 100, descriptors(250)) for _ in range(12)]
    # near copies of some views' descriptors (and unrelated ones), so that the ratio test keeps some
    near = np.concatenate([v[1][:20] for v in views[:6]])
    if kind == "orb":
        near = near ^ (rng.random(near.shape) < 0.02).astype(np.uint8)
    else:
        near = near + rng.normal(0, 0.01, near.shape).astype(np.float32)
    query = np.concatenate([near, descriptors(200)]).astype(dtype)
    runs = []
    for draws in (0, 1, 5):
        for _ in range(draws):
            cv2.randu(np.zeros(8), 0, 1)  # what any other user of cv::theRNG() does
        index = keypoint_index(views, np.arange(12), kind)
        runs.append((index_matches(index, query), index.matcher.knnSearch(query, 8, params=_SEARCH)[0]))
    assert len(runs[0][0]) > 0
    for matches, neighbours in runs[1:]:
        np.testing.assert_array_equal(matches, runs[0][0])
        np.testing.assert_array_equal(neighbours, runs[0][1])  # every neighbour, not only the kept matches
