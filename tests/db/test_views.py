"""kinrec.db.views.ModelViews: building from records and taking subsets."""

from __future__ import annotations

import numpy as np
import pytest
from db_synthetic import make_view
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.db import ModelViews


def test_from_records_columns_and_ragged_clouds(views) -> None:
    records = views("a", 2) + views("b", 3, pose=False)
    mv = ModelViews.from_records(records)
    assert len(mv) == 5
    assert mv.names.tolist() == ["a", "a", "b", "b", "b"]
    assert mv.cloud_offsets[0] == 0 and mv.cloud_offsets[-1] == len(mv.cloud_points)
    for i, r in enumerate(records):
        np.testing.assert_array_equal(mv.cloud(i), r.cloud)
        np.testing.assert_array_equal(mv.normals(i), r.cloud_normals)
        for k, v in r.descriptors.items():
            np.testing.assert_array_equal(mv.descriptors[k][i], v)
        np.testing.assert_array_equal(mv.centroids[i], r.centroid)
    assert mv.cloud_points.dtype == np.float32 and mv.cloud_offsets.dtype == np.int64
    assert not np.isnan(mv.poses[:2]).any() and np.isnan(mv.poses[2:]).all()
    assert mv.view_ids is None and mv.stats == {}


def test_from_records_drops_normals_unless_all_have_them(views) -> None:
    mv = ModelViews.from_records(views("a", 2) + views("b", 1, normals=False))
    assert mv.cloud_normals is None and mv.normals(0) is None


def test_from_records_refuses_missing_descriptor(rng) -> None:
    with pytest.raises(ValueError, match="lacks descriptors"):
        ModelViews.from_records([make_view(rng, descriptors={"vfh": 308}),
                                 make_view(rng, descriptors={"crh": 90})])


def test_from_records_empty() -> None:
    mv = ModelViews.from_records([])
    assert len(mv) == 0 and mv.cloud_points.shape == (0, 3) and mv.cloud_offsets.tolist() == [0]
    assert mv.poses.shape == (0, 4, 4) and mv.centroids.shape == (0, 3)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 7), data=st.data())
def test_subset_equals_from_records_of_the_kept_records(n: int, data) -> None:
    rng = np.random.default_rng(n)
    records = [make_view(rng, name=f"o{i % 3}", index=i, n_cloud=int(rng.integers(0, 6))) for i in range(n)]
    mv = ModelViews.from_records(records)
    mv.view_ids = np.arange(10, 10 + n)
    if data.draw(st.booleans(), label="mask"):
        keep = np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n), label="keep"))
        idx = np.flatnonzero(keep)
    else:
        idx = np.array(data.draw(st.lists(st.integers(0, n - 1), max_size=n), label="idx"), dtype=np.int64)
        keep = idx.tolist()  # a plain list, possibly empty, unordered, with repeats
    sub = mv.subset(keep)
    want = ModelViews.from_records([records[i] for i in idx])
    assert len(sub) == len(idx)
    assert sub.names.tolist() == want.names.tolist()
    np.testing.assert_array_equal(sub.cloud_offsets, want.cloud_offsets)
    np.testing.assert_array_equal(sub.cloud_points, want.cloud_points)
    np.testing.assert_array_equal(sub.poses, want.poses)
    for k in mv.descriptors:
        np.testing.assert_array_equal(sub.descriptors[k], mv.descriptors[k][idx])
    assert sub.view_ids.tolist() == (10 + idx).tolist()
    assert (sub.cloud_normals is None) == (mv.cloud_normals is None)
    if sub.cloud_normals is not None and len(idx):
        np.testing.assert_array_equal(sub.cloud_normals, want.cloud_normals)


def test_subset_refuses_mask_of_wrong_length(views) -> None:
    mv = ModelViews.from_records(views("a", 3))
    with pytest.raises(ValueError, match="mask"):
        mv.subset(np.array([True, False]))
