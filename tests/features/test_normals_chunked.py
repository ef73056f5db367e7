"""Radius normals of large clouds are gathered in chunks (bounded memory) with the same neighbourhoods."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.features import _normals as normals_module
from kinrec.features import estimate_normals


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(50, 3000), radius=st.sampled_from([0.01, 0.02, 0.05]),
       chunk=st.sampled_from([300, 5_000, 100_000]))
def test_chunked_neighbourhoods_give_the_same_normals(seed: int, n: int, radius: float, chunk: int) -> None:
    rng = np.random.default_rng(seed)
    points = (rng.random((n, 3)) * [0.2, 0.2, 0.05] + [0, 0, 0.8]).astype(np.float32)
    whole = estimate_normals(points, radius=radius)
    old = normals_module._PAIRS_MAX_POINTS, normals_module._CHUNK_NEIGHBOURS
    normals_module._PAIRS_MAX_POINTS, normals_module._CHUNK_NEIGHBOURS = 0, chunk
    try:
        chunked = estimate_normals(points, radius=radius)
    finally:
        normals_module._PAIRS_MAX_POINTS, normals_module._CHUNK_NEIGHBOURS = old
    np.testing.assert_array_equal(np.isnan(whole), np.isnan(chunked))
    ok = np.isfinite(whole).all(axis=1)
    # Sums in another order: equal to a float32 rounding at most.
    np.testing.assert_allclose(chunked[ok], whole[ok], rtol=0, atol=1e-6)


def test_a_dense_cloud_stays_within_memory() -> None:
    """250k points 0.5 mm apart, radius 3 mm (~110 neighbours each): the pair list would take ~2 GB,
    the chunks a few hundred MB."""
    import resource

    rng = np.random.default_rng(0)
    side = 500
    u, v = np.meshgrid(np.arange(side), np.arange(side))
    points = np.stack([u * 0.0005, v * 0.0005, 0.8 + 0.0001 * rng.random((side, side))], axis=-1)
    points = points.reshape(-1, 3).astype(np.float32)
    assert len(points) > normals_module._PAIRS_MAX_POINTS  # the chunked path
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    normals = estimate_normals(points, radius=0.003)
    grown_mib = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024
    assert np.isfinite(normals).all()
    assert np.abs(normals[:, 2]).min() > 0.99  # a plane facing the camera
    assert grown_mib < 1000, f"peak grew by {grown_mib:.0f} MiB"
