"""Matching detections to ground truth: IoUs, thresholds, one-to-one assignment."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.evaluate.matching import MatchCriteria, box_iou, index_iou, mask_iou, match_regions


@dataclass
class R:
    indices: np.ndarray | None = None
    mask: np.ndarray | None = None
    bbox: tuple | None = None
    centroid: np.ndarray | None = None


def test_ious_hand_cases():
    assert index_iou(np.array([1, 2, 3, 4]), np.array([3, 4, 5])) == pytest.approx(2 / 5)
    assert index_iou(np.array([], int), np.array([], int)) == 0.0
    a = np.zeros((3, 3), bool)
    b = np.zeros((3, 3), bool)
    a[0, :] = True
    b[:, 0] = True
    assert mask_iou(a, b) == pytest.approx(1 / 5)
    valid = np.ones((3, 3), bool)
    valid[0, 2] = False
    assert mask_iou(a, b, valid) == pytest.approx(1 / 4)
    # inclusive pixel boxes: 3x3 and 3x3 overlapping in 2x3
    assert box_iou((0, 0, 2, 2), (1, 0, 3, 2)) == pytest.approx(6 / 12)
    assert box_iou((0, 0, 1, 1), (5, 5, 6, 6)) == 0.0


def test_match_prefers_masks_then_boxes_then_centroids():
    gts = [R(indices=np.arange(0, 10)), R(bbox=(0, 0, 9, 9)), R(centroid=np.array([0, 0, 1.0]))]
    dets = [R(centroid=np.array([0.01, 0, 1.0])), R(indices=np.arange(2, 10), bbox=(50, 50, 60, 60)),
            R(bbox=(1, 0, 9, 9))]
    m = match_regions(dets, gts)
    assert list(m.det_to_gt) == [2, 0, 1] and list(m.gt_to_det) == [1, 2, 0]
    assert m.criterion[1, 0] == "mask" and m.criterion[2, 1] == "box" and m.criterion[0, 2] == "centroid"
    assert m.iou[1] == pytest.approx(0.8) and np.isnan(m.iou[0])


def test_thresholds_and_valid_points():
    gt = [R(indices=np.arange(10))]
    assert match_regions([R(indices=np.arange(5, 15))], gt).det_to_gt[0] == -1  # IoU 1/3
    assert match_regions([R(indices=np.arange(5, 15))], gt,
                         criteria=MatchCriteria(iou_min=0.3)).det_to_gt[0] == 0
    valid = np.ones(20, bool)
    valid[10:15] = False  # the detection's extra points are invalid readings: IoU 5/10
    assert match_regions([R(indices=np.arange(5, 15))], gt, valid=valid).det_to_gt[0] == 0
    far = R(centroid=np.array([0.0, 0.06, 1.0]))
    assert match_regions([far], [R(centroid=np.array([0.0, 0, 1.0]))]).det_to_gt[0] == -1


def test_one_to_one_maximises_matches():
    # two detections both overlap gt0 by box; det1 also fits gt1. Greedy by IoU would give det1->gt0
    # and leave det0 unmatched; the assignment matches both.
    gts = [R(bbox=(0, 0, 9, 9)), R(bbox=(2, 0, 11, 9))]
    dets = [R(bbox=(0, 0, 7, 9)), R(bbox=(1, 0, 10, 9))]
    m = match_regions(dets, gts)
    assert sorted(m.pairs) == [(0, 0), (1, 1)]


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 60), st.integers(1, 30)), min_size=0, max_size=6),
       st.lists(st.tuples(st.integers(0, 60), st.integers(1, 30)), min_size=0, max_size=6))
def test_matching_is_one_to_one_and_above_threshold(dets, gts):
    d = [R(indices=np.arange(a, a + n)) for a, n in dets]
    g = [R(indices=np.arange(a, a + n)) for a, n in gts]
    m = match_regions(d, g)
    matched = m.det_to_gt[m.det_to_gt >= 0]
    assert len(set(matched.tolist())) == len(matched)
    for i, j in m.pairs:
        assert m.gt_to_det[j] == i and index_iou(d[i].indices, g[j].indices) >= 0.5
