"""Keypoint matching of the 2D image pipeline (Neves et al.): SIFT or ORB inside the object's mask,
Lowe's ratio test, and the RANSAC homography's inlier count as the match confidence.

- SIFT (Lowe 2004, ``cv2.SIFT_create``): 128 float descriptors, matched with FLANN's randomised
  kd-trees (``cv2.FlannBasedMatcher``, 5 trees, 50 checks: OpenCV's matching tutorial).
- ORB (Rublee et al. 2011, ``cv2.ORB_create``): 32-byte binary descriptors, the patent-free stand-in
  for the paper's SURF, matched pairwise by brute force in Hamming distance (``cv2.BFMatcher(NORM_HAMMING)``)
- Ratio test: a match is good when its nearest neighbour is closer than ``ratio`` times the second
  nearest (Lowe's 0.8, which rejects 90 % of false matches for 5 % of the true ones).
- Confidence: with at least ``min_matches`` good matches (OpenCV's homography tutorial: 10), the
  number of inliers of ``cv2.findHomography(..., RANSAC, 5 px)``; else 0.
- Against a whole database (``KeypointIndex``, Lowe 2004 section 7): one matcher over all views'
  descriptors stacked, trained once; each query descriptor's nearest neighbour votes for its view
  when it passes the ratio test against the nearest neighbour of a *different object* (other views
  of the same object hold near-copies of the true match, which the plain test would reject), and
  only the best-voted views are checked by RANSAC.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

KeypointKind = Literal["sift", "orb"]
RATIO = 0.8
MIN_MATCHES = 10
RANSAC_PX = 5.0
N_FEATURES = 500  # ORB's default; SIFT keeps all it finds (0) unless told
_BORDER = 32  # ORB drops keypoints within its 31-pixel edge threshold of the image border


def descriptor_shape(kind: KeypointKind) -> tuple[int, np.dtype]:
    """(length, dtype) of one descriptor: SIFT (128, float32), ORB (32, uint8)."""
    if kind == "sift":
        return 128, np.dtype(np.float32)
    if kind == "orb":
        return 32, np.dtype(np.uint8)
    raise ValueError(f"kind must be 'sift' or 'orb', not {kind!r}")


def _detector(kind: KeypointKind, n_features: int | None):
    import cv2

    if kind == "sift":
        return cv2.SIFT_create(nfeatures=0 if n_features is None else n_features)
    if kind == "orb":
        return cv2.ORB_create(nfeatures=N_FEATURES if n_features is None else n_features)
    raise ValueError(f"kind must be 'sift' or 'orb', not {kind!r}")


def detect_keypoints(gray: np.ndarray, mask: np.ndarray, kind: KeypointKind = "orb", *,
                     n_features: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Keypoints and descriptors of an object: SIFT or ORB on the grey image inside its mask.

    The detector runs on the mask's box (padded by ORB's 32-pixel border), not the whole frame.

    Args:
        gray: (H, W) uint8 grey image (``cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)``).
        mask: (H, W) bool object mask.
        kind: "sift" or "orb".
        n_features: the detector's cap (ORB default 500, SIFT default unlimited).

    Returns:
        (xy, descriptors): (K, 2) float32 keypoint positions in the full image, and (K, 128) float32
        (SIFT) or (K, 32) uint8 (ORB) descriptors; K = 0 gives empty arrays of those widths.
    """
    from kinrec.features._roi import crop_roi

    size, dtype = descriptor_shape(kind)
    img, roi_mask, (u0, v0) = crop_roi(np.asarray(gray), mask, pad=_BORDER)
    if roi_mask.sum() == 0:
        return np.zeros((0, 2), np.float32), np.zeros((0, size), dtype)
    keypoints, desc = _detector(kind, n_features).detectAndCompute(
        np.ascontiguousarray(img, dtype=np.uint8), roi_mask.astype(np.uint8))
    if desc is None or not keypoints:
        return np.zeros((0, 2), np.float32), np.zeros((0, size), dtype)
    xy = np.array([k.pt for k in keypoints], np.float32) + np.array([u0, v0], np.float32)
    return xy, np.ascontiguousarray(desc, dtype=dtype)


def _matcher(kind: KeypointKind):
    import cv2

    if kind == "sift":
        return cv2.FlannBasedMatcher({"algorithm": 1, "trees": 5}, {"checks": 50})  # 1: FLANN_INDEX_KDTREE
    return cv2.BFMatcher(cv2.NORM_HAMMING)


def ratio_matches(query: np.ndarray, train: np.ndarray, kind: KeypointKind = "orb", *,
                  ratio: float = RATIO) -> np.ndarray:
    """Good matches of query descriptors among train descriptors by Lowe's ratio test.

    Args:
        query: (Q, D) descriptors of the scene object; train: (T, D) of one database view (same
            kind: float32 SIFT or uint8 ORB).
        kind: "sift" (FLANN, L2) or "orb" (brute force, Hamming).
        ratio: keep a match when d1 < ratio * d2 (its two nearest train descriptors).

    Returns:
        (M, 2) int32 [query index, train index] pairs, M <= Q; empty when either side has fewer
        than 2 descriptors (no second neighbour to compare with).
    """
    if len(query) < 2 or len(train) < 2:
        return np.zeros((0, 2), np.int32)
    if kind == "sift":
        import cv2

        cv2.setRNGSeed(INDEX_SEED)  # the matcher builds randomised kd-trees (see INDEX_SEED)
    pairs = _matcher(kind).knnMatch(query, train, k=2)
    good = [(m.queryIdx, m.trainIdx) for m, n in (p for p in pairs if len(p) == 2)
            if m.distance < ratio * n.distance]
    return np.array(good, np.int32).reshape(-1, 2)


def homography_inliers(query_xy: np.ndarray, train_xy: np.ndarray, matches: np.ndarray, *,
                       min_matches: int = MIN_MATCHES, reproj_px: float = RANSAC_PX) -> int:
    """Inliers of the RANSAC homography between matched keypoints: the match's confidence.

    Args:
        query_xy: (Q, 2) float32 scene keypoints; train_xy: (T, 2) the view's.
        matches: (M, 2) int [query index, train index] good matches (``ratio_matches``).
        min_matches: fewer good matches than this (and never fewer than 4, a homography's minimum)
            give 0.
        reproj_px: RANSAC's reprojection threshold (pixels).

    Returns:
        int: the number of matches consistent with the homography, 0 when there are too few
        matches or no homography is found.
    """
    import cv2

    m = np.asarray(matches).reshape(-1, 2)
    if len(m) < max(min_matches, 4):
        return 0
    src = np.asarray(query_xy, np.float32)[m[:, 0]].reshape(-1, 1, 2)
    dst = np.asarray(train_xy, np.float32)[m[:, 1]].reshape(-1, 1, 2)
    h, inliers = cv2.findHomography(src, dst, cv2.RANSAC, reproj_px)
    if h is None or inliers is None:
        return 0
    return int(inliers.sum())


def packed_size(kind: KeypointKind, capacity: int) -> int:
    """Length of ``pack_keypoints``' vector for ``capacity`` keypoints: 1 + 2 C + C D."""
    size, _ = descriptor_shape(kind)
    return 1 + capacity * (2 + size)


def pack_keypoints(xy: np.ndarray, descriptors: np.ndarray, kind: KeypointKind, capacity: int) -> np.ndarray:
    """One fixed-length float32 row holding a view's keypoints, for a (V, D) descriptor store.

    Layout: [K, x_1, y_1, ..., x_C, y_C, d_1 (D values), ..., d_C], zero-padded after the K-th
    keypoint; ORB's bytes are stored as their values 0-255 (exact in float32). Keypoints beyond
    ``capacity`` are dropped (the detector's strongest come first).

    Args:
        xy: (K, 2) float keypoint positions; descriptors: (K, D) as ``detect_keypoints`` returns.
        kind: "sift" or "orb"; capacity: C, the row's keypoint slots.

    Returns:
        (packed_size(kind, capacity),) float32.
    """
    size, _ = descriptor_shape(kind)
    k = min(len(xy), capacity)
    out = np.zeros(packed_size(kind, capacity), np.float32)
    out[0] = k
    out[1:1 + 2 * k] = np.asarray(xy, np.float32)[:k].ravel()
    start = 1 + 2 * capacity
    out[start:start + k * size] = np.asarray(descriptors)[:k].astype(np.float32).ravel()
    return out


def unpack_keypoints(row: np.ndarray, kind: KeypointKind) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of ``pack_keypoints``: ((K, 2) float32 xy, (K, D) descriptors of ``kind``'s dtype)."""
    size, dtype = descriptor_shape(kind)
    row = np.asarray(row, np.float32).ravel()
    capacity = (len(row) - 1) // (2 + size)
    if len(row) != packed_size(kind, capacity) or not np.isfinite(row[0]):
        raise ValueError(f"not a packed {kind} row of length 1 + C * {2 + size}: {len(row)}")
    k = int(row[0])
    xy = row[1:1 + 2 * k].reshape(k, 2).copy()
    start = 1 + 2 * capacity
    return xy, row[start:start + k * size].reshape(k, size).astype(dtype)


NEIGHBOURS = 8
"""Neighbours fetched per query descriptor in a database index: the first of them from another object
than the nearest gives the ratio test's second distance (mOSD/learn keeps at most 5 views of an
object among the nearest, so 8 nearly always reaches one)."""


LSH = {"algorithm": 6, "table_number": 6, "key_size": 20, "multi_probe_level": 1}
"""FLANN's multi-probe LSH for ORB's binary descriptors (6: FLANN_INDEX_LSH). OpenCV's tutorial
gives 6 tables of 12-bit keys; 20-bit keys make a query against 100 views (34 000 descriptors) 4x
faster (11 ms instead of 45 ms CPU for 400 descriptors) for fewer exact nearest neighbours found
(measured on mosd/learn objects; brute-force Hamming takes 86 ms)."""


INDEX_SEED = 0
"""Seed of OpenCV's RNG when a FLANN index is built: FLANN draws the LSH tables' key bits (ORB) and
the kd-trees' shuffles and split choices (SIFT) from the thread's ``cv::theRNG()``, so without it an
index, and so the matches, depended on whatever had used that RNG before in the thread
(segmentation's k-means, an earlier index): the same query gave other inliers in a long-lived
process, an evaluation fold, or a bench run after another."""

_SEARCH = {"checks": 50}
"""FLANN search parameters of a database index (OpenCV's matching tutorial)."""


@dataclass(frozen=True)
class KeypointIndex:
    """All database views' descriptors in one trained matcher (built once, by ``keypoint_index``).

    kind: "sift" or "orb"; matcher: the built ``cv2.flann_Index`` over ``train`` (SIFT: randomised
    kd-trees; ORB: multi-probe LSH in Hamming distance, ``LSH``), None when there are no descriptors.
    It is the index ``cv2.FlannBasedMatcher`` builds and searches, with the same parameters, queried
    directly so that neighbours come back as arrays instead of one Python ``DMatch`` each (2 ms of a
    400-descriptor query);
    view_of: (N,) int32 the view of each stacked descriptor; local: (N,) int32 its index within the
    view; group_of_view: (V,) int32 the object (e.g. name code) of each view; xy: the (K_v, 2)
    float32 keypoints of each view.
    """

    kind: KeypointKind
    matcher: Any
    train: np.ndarray
    view_of: np.ndarray
    local: np.ndarray
    group_of_view: np.ndarray
    xy: tuple[np.ndarray, ...]


def keypoint_index(views: list[tuple[np.ndarray, np.ndarray]], groups: np.ndarray,
                   kind: KeypointKind = "orb") -> KeypointIndex:
    """One matcher over the stacked descriptors of all views.

    Args:
        views: per view, (xy (K_v, 2) float32, descriptors (K_v, D)) as ``unpack_keypoints`` gives.
        groups: (V,) int object of each view (views of one object share it).
        kind: "sift" (FLANN kd-trees, 5 trees: OpenCV's tutorial) or "orb" (FLANN LSH, ``LSH``).
    """
    import cv2

    size, dtype = descriptor_shape(kind)
    descs = [np.asarray(d, dtype).reshape(-1, size) for _, d in views]
    counts = np.array([len(d) for d in descs], np.int64)
    train = np.ascontiguousarray(np.concatenate(descs) if descs else np.zeros((0, size), dtype))
    view_of = np.repeat(np.arange(len(descs), dtype=np.int32), counts)
    local = (np.arange(len(train)) - np.repeat(np.cumsum(counts) - counts, counts)).astype(np.int32)
    params = {"algorithm": 1, "trees": 5} if kind == "sift" else dict(LSH)  # 1: FLANN_INDEX_KDTREE
    # LSH: Hamming distance (OpenCV's flann picks it for the LSH algorithm, as the matcher does)
    cv2.setRNGSeed(INDEX_SEED)  # FLANN's random choices: the same index whatever ran before
    matcher = cv2.flann_Index(train, params) if len(train) else None
    return KeypointIndex(kind=kind, matcher=matcher, train=train, view_of=view_of, local=local,
                         group_of_view=np.asarray(groups, np.int32).ravel(),
                         xy=tuple(np.asarray(xy, np.float32).reshape(-1, 2) for xy, _ in views))


def index_matches(index: KeypointIndex, query: np.ndarray, *, ratio: float = RATIO,
                  neighbours: int = NEIGHBOURS) -> np.ndarray:
    """Good matches of query descriptors against a whole database, by Lowe's ratio test.

    A query descriptor's nearest database descriptor is a good match when its distance d1 is below
    ``ratio`` times d2, the distance of the nearest descriptor of another object than the first's.
    When none of the ``neighbours`` nearest is of another object, d2 is taken as the last one's
    distance (a lower bound of the true d2: the test is then only harder to pass); when the index
    returns fewer (LSH: no other descriptor shares the query's hash buckets), the match is kept.

    Args:
        index: from ``keypoint_index``; query: (Q, D) descriptors of ``index.kind``'s dtype.

    Returns:
        (M, 3) int32 [query index, view, index within the view], M <= Q.
    """
    size, dtype = descriptor_shape(index.kind)
    query = np.ascontiguousarray(np.asarray(query, dtype).reshape(-1, size))
    if len(query) == 0 or len(index.train) < 2:
        return np.zeros((0, 3), np.int32)
    k = int(min(max(neighbours, 2), len(index.train)))
    found_idx, found_dist = index.matcher.knnSearch(query, k, params=dict(_SEARCH))
    idx = np.asarray(found_idx, np.int64).reshape(len(query), k)
    found = idx >= 0  # LSH leaves a slot -1 when fewer than k descriptors share the query's buckets
    dist = np.asarray(found_dist).reshape(len(query), k)
    if index.kind == "sift":
        dist = np.sqrt(dist, dtype=np.float32)  # FLANN's L2 is squared; the matcher's DMatch gives sqrtf
    dist = dist.astype(np.float64)
    dist[~found] = np.inf
    group = np.where(found, index.group_of_view[index.view_of[np.where(found, idx, 0)]], -1)
    other = found & (group != group[:, :1])
    other[:, 0] = False
    # d2: the first neighbour of another object; else the k-th neighbour's distance when k were
    # found; else (LSH found fewer: no other descriptor shares the query's hash buckets) infinite
    n_found = found.sum(axis=1)
    first_other = np.where(other.any(axis=1), np.argmax(other, axis=1), k - 1)
    d2 = np.where(other.any(axis=1) | (n_found == k), dist[np.arange(len(query)), first_other], np.inf)
    good = found[:, 0] & (dist[:, 0] < ratio * d2)
    q = np.flatnonzero(good)
    t = idx[q, 0]
    return np.stack([q, index.view_of[t], index.local[t]], axis=1).astype(np.int32).reshape(-1, 3)
