"""VFH against PCL 1.13 (both binnings, both normal sets) and its invariances."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rigid import moved, rotations, scales, translations

from kinrec.features import VFH_SIZE, vfh

KEYS = ("file_normals", "estimated_normals")
BINNINGS = (("pcl", "vfh"), ("paper", "vfh_paper"))


def _bins_off(ours: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.flatnonzero(np.abs(ours - ref) > 1e-3)


@pytest.mark.parametrize("binning,field", BINNINGS)
@pytest.mark.parametrize("key", KEYS)
def test_vfh_matches_pcl_on_all_views(ref_views, key, binning, field):
    total_off = 0
    for view in ref_views:
        pts, nrm = view.normal_set(key)
        ours = vfh(pts, nrm, binning=binning)
        ref = np.asarray(view.record[key][field], dtype=np.float32)
        off = _bins_off(ours, ref)
        # a value on a bin edge moves one increment (100/(N-1) or 100/N) to a neighbouring bin
        incr = 100.0 / (len(pts) - 1)
        assert len(off) <= 2, f"{view.name}: bins {off.tolist()} differ"
        assert np.all(np.abs(ours[off] - ref[off]) <= incr * 1.01 + 1e-3), view.name
        total_off += len(off)
    assert total_off <= 12


@pytest.mark.parametrize("binning,field", BINNINGS)
def test_vfh_matches_pcl_on_samples(ref_samples, binning, field):
    for view in ref_samples:
        for key in KEYS:
            if view.record[key] is None:
                continue
            pts, nrm = view.normal_set(key)
            ref = np.asarray(view.record[key][field], dtype=np.float32)
            assert len(_bins_off(vfh(pts, nrm, binning=binning), ref)) <= 2, (view.name, key)


def test_vfh_layout_and_block_sums(one_view):
    pts, nrm = one_view.normal_set("file_normals")
    for binning in ("pcl", "paper"):
        h = vfh(pts, nrm, binning=binning)
        assert h.shape == (VFH_SIZE,) and h.dtype == np.float32
        for block in (slice(0, 45), slice(45, 90), slice(90, 135), slice(180, 308)):
            assert h[block].sum() == pytest.approx(100.0, abs=0.05)
        assert not h[135:180].any()
    # PCL 1.13 bins the cosines like angles: only bins 15..29 of the f2 / f3 blocks can be hit
    h = vfh(pts, nrm, binning="pcl")
    assert not h[45:60].any() and not h[75:90].any() and not h[90:105].any() and not h[120:135].any()
    # f1 is binned the same way in both
    np.testing.assert_array_equal(h[:45], vfh(pts, nrm, binning="paper")[:45])


def test_vfh_size_component(one_view):
    pts, nrm = one_view.normal_set("file_normals")
    h = vfh(pts, nrm, size_component=True)
    assert h[135:180].sum() == pytest.approx(100.0, abs=0.05)
    np.testing.assert_array_equal(np.delete(h, np.s_[135:180]),
                                  np.delete(vfh(pts, nrm), np.s_[135:180]))


def test_vfh_given_centroid_equals_default(one_view):
    pts, nrm = one_view.normal_set("file_normals")
    from kinrec.features import centroid_f32

    np.testing.assert_array_equal(vfh(pts, nrm, centroid=centroid_f32(pts)), vfh(pts, nrm))


def test_vfh_rejects_bad_input(one_view):
    pts, nrm = one_view.normal_set("file_normals")
    with pytest.raises(ValueError):
        vfh(pts, nrm[:-1])
    with pytest.raises(ValueError):
        vfh(pts, nrm, binning="1.10")


def _view_subset(view, seed: int):
    pts, nrm = view.normal_set("file_normals")
    idx = np.random.default_rng(seed).choice(len(pts), size=600, replace=False)
    return pts[idx], nrm[idx]


@settings(max_examples=15, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31), binning=st.sampled_from(["pcl", "paper"]))
def test_vfh_invariant_to_point_order(one_view, seed, binning):
    pts, nrm = _view_subset(one_view, seed)
    perm = np.random.default_rng(seed + 1).permutation(len(pts))
    a = vfh(pts, nrm, binning=binning)
    b = vfh(pts[perm], nrm[perm], binning=binning)
    # float sums in another order: the centroid moves by an ulp, at most one pair changes bin
    assert np.count_nonzero(np.abs(a - b) > 1e-3) <= 2


@settings(max_examples=15, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31), shift=st.tuples(*[st.floats(-0.5, 0.5)] * 3),
       binning=st.sampled_from(["pcl", "paper"]))
def test_vfh_invariant_to_translation_with_the_viewpoint(one_view, seed, shift, binning):
    pts, nrm = _view_subset(one_view, seed)
    t = np.asarray(shift, dtype=np.float32)
    a = vfh(pts, nrm, binning=binning)
    b = vfh(pts + t, nrm, binning=binning, viewpoint=t)
    # translation changes the float rounding of the centroid differences: a few pairs may move bin
    assert np.count_nonzero(np.abs(a - b) > 1e-3) <= 6
    assert np.abs(a - b).sum() <= 6 * 100.0 / (len(pts) - 1) + 1e-2


@settings(max_examples=15, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31), rot=rotations, shift=translations, binning=st.sampled_from(["pcl", "paper"]))
def test_vfh_invariant_to_a_rigid_motion_of_view_and_viewpoint(one_view, seed, rot, shift, binning):
    # Moving the object and the sensor together changes nothing the descriptor sees.
    pts, nrm = _view_subset(one_view, seed)
    a = vfh(pts, nrm, binning=binning)
    b = vfh(*moved(pts, nrm, rot, shift), binning=binning, viewpoint=shift)
    assert np.count_nonzero(np.abs(a - b) > 1e-3) <= 6
    assert np.abs(a - b).sum() <= 6 * 100.0 / (len(pts) - 1) + 1e-2


@settings(max_examples=15, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31), scale=scales)
def test_vfh_invariant_to_scale_about_the_viewpoint(one_view, seed, scale):
    # Angles do not see scale, and neither does the unit view direction of the paper's binning;
    # PCL >= 1.10.1 normalises (vp - c, -1) as a 4-vector, so only its shape bins are scale-free.
    pts, nrm = _view_subset(one_view, seed)
    scaled = (pts.astype(np.float64) * scale).astype(np.float32)
    a, b = vfh(pts, nrm), vfh(scaled, nrm)
    assert np.count_nonzero(np.abs(a - b) > 1e-3) <= 6
    a, b = vfh(pts, nrm, binning="pcl"), vfh(scaled, nrm, binning="pcl")
    assert np.count_nonzero(np.abs(a[:180] - b[:180]) > 1e-3) <= 6


def test_pcl_binning_viewpoint_block_is_not_scale_free(one_view):
    # The documented PCL >= 1.10.1 quirk, so the test above asserts no more than is true.
    pts, nrm = one_view.normal_set("file_normals")
    a, b = vfh(pts, nrm, binning="pcl"), vfh(pts * np.float32(3.0), nrm, binning="pcl")
    assert np.abs(a[180:] - b[180:]).sum() > 10.0
