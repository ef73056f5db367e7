"""The pair features shared by VFH and FPFH (PCL's computePairFeatures) and the float32 helpers."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.features._pair import _acos_greater, pair_features, sequential_sum, sequential_sums


def _reference_features(p1, n1, p2, n2):
    """Float64 transcription of Rusu's Darboux-frame features with PCL's source/target choice."""
    d = p2 - p1
    f4 = np.linalg.norm(d)
    a1, a2 = n1 @ d / f4, n2 @ d / f4
    if np.arccos(abs(a1)) > np.arccos(abs(a2)):
        u, m, d, f3 = n2, n1, -d, -a2
    else:
        u, m, f3 = n1, n2, a1
    v = np.cross(d, u)
    v /= np.linalg.norm(v)
    w = np.cross(u, v)
    return np.arctan2(w @ m, u @ m), v @ m, f3, f4, np.hypot(w @ m, u @ m)


unit = st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda t: 0.1 < np.linalg.norm(t))
point = st.tuples(*[st.floats(-0.1, 0.1)] * 3)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(p1=point, p2=point, n1=unit, n2=unit)
def test_pair_features_follow_the_definition(p1, p2, n1, n2):
    p1, p2 = np.array(p1), np.array(p2)
    n1, n2 = np.array(n1) / np.linalg.norm(n1), np.array(n2) / np.linalg.norm(n2)
    if np.linalg.norm(p2 - p1) < 1e-3:
        return
    d = (p2 - p1) / np.linalg.norm(p2 - p1)
    if abs(abs(n1 @ d) - abs(n2 @ d)) < 1e-4 or min(np.linalg.norm(np.cross(d, n)) for n in (n1, n2)) < 1e-3:
        return  # near a source/target tie or a degenerate frame: float32 may legitimately choose otherwise
    f1, f2, f3, f4, ok = pair_features(*(np.asarray(a, np.float32)[None] for a in (p1, n1, p2, n2)))
    assert ok[0]
    e1, e2, e3, e4, radius = _reference_features(p1, n1, p2, n2)
    if radius > 1e-2:  # f1 is undefined when m is normal to the u-w plane
        assert abs((f1[0] - e1 + np.pi) % (2 * np.pi) - np.pi) < 1e-3 / radius
    np.testing.assert_allclose([f2[0], f3[0], f4[0]], [e2, e3, e4], atol=1e-4)


def test_degenerate_pairs_are_skipped():
    p = np.zeros((3, 3), np.float32)
    n = np.tile(np.array([0, 0, 1], np.float32), (3, 1))
    q = np.array([[0, 0, 0], [0, 0, 0.1], [0.1, 0, 0]], np.float32)  # same point; d parallel to n; fine
    *_, ok = pair_features(p, n, q, n)
    assert ok.tolist() == [False, False, True]


def test_acos_comparison_like_pcl():
    x1 = np.array([0.2, 0.5, 0.3, 0.797825, 0.4], np.float32)
    x2 = np.array([0.5, 0.2, 0.3, 1.0000035, np.nextafter(np.float32(0.4), np.float32(1))], np.float32)
    greater, tie = _acos_greater(x1, x2)
    # acos is decreasing; acos(> 1) is NaN, and a comparison with NaN is false (PCL then does not swap)
    assert greater.tolist() == [True, False, False, False, greater[4]]
    assert tie[2] and not tie[:2].any() and not tie[3]
    # one ulp apart near 0.4: acosf rounds both to the same float or to neighbours, never reversed
    assert not (greater[4] and tie[4])


def test_sequential_float_sums():
    table = sequential_sums(np.float32(100 / 3483), 3483)
    acc = np.float32(0)
    for k in range(1, 3484):
        acc = np.float32(acc + np.float32(100 / 3483))
        if k % 500 == 0 or k == 3483:
            assert table[k] == acc
    assert table[0] == 0 and table[3483] != np.float32(100.0)  # float32 drift: why the table exists
    values = np.random.default_rng(0).random((1000, 3)).astype(np.float32)
    acc = np.zeros(3, np.float32)
    for row in values:
        acc = (acc + row).astype(np.float32)
    np.testing.assert_array_equal(sequential_sum(values), acc)
