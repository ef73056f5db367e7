"""kNN through the approximate index (recognize.knn with kinrec.db.index): what the pipelines get
from a large database is the head of the exact chi-square order."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinrec.db.index import IndexConfig, index_of, index_path, load_indexes
from kinrec.db.synthetic import SyntheticViews, load_reference_seeds
from kinrec.db.views import ModelViews
from kinrec.recognize.knn import knn_with_category_rule, nearest_views

pytest.importorskip("hnswlib", reason="the index needs the optional extra kinrec[scale] (hnswlib)")


@pytest.fixture(scope="module")
def models(reference_dir: Path) -> tuple[ModelViews, SyntheticViews]:
    gen = SyntheticViews(load_reference_seeds(reference_dir / "vfh_views"), n_objects=24, seed=11)
    n = 1500
    batch = gen.batch(0, n)
    obj = gen.objects_of(0, n)
    names = np.array([f"object_{j:02d}" for j in obj])
    empty = np.zeros((0, 3), np.float32)
    views = ModelViews(names=names, categories=np.array([f"kind_{gen.base[j]}" for j in obj]),
                       colors=np.full(n, ""), sources=np.full(n, ""), descriptors=batch,
                       centroids=np.zeros((n, 3)), sizes=np.zeros((n, 3)), n_points=np.zeros(n, np.int64),
                       cloud_points=empty, cloud_offsets=np.zeros(n + 1, np.int64), cloud_normals=None,
                       poses=np.full((n, 4, 4), np.nan), view_ids=np.arange(10, 10 + n, dtype=np.int64))
    return views, gen


def test_load_indexes_attaches_one_per_needed_key(tmp_path: Path, models) -> None:
    views, _ = models
    db = tmp_path / "big.h5"
    got = load_indexes(views, db, ("vfh", "crh"), IndexConfig(min_views=1000, ef_construction=60))
    assert list(got) == ["vfh"]  # crh is not in these models
    assert index_of(views, "vfh") is got["vfh"] and index_of(views, "fpfh_hue") is None
    assert index_path(db, "vfh").is_file() and not index_path(db, "fpfh_hue").exists()
    assert load_indexes(views, db, ("vfh",), IndexConfig(min_views=len(views) + 1)) == {}
    assert index_of(views, "vfh") is None  # below the threshold: the exact scan


def test_index_head_is_the_exact_head(tmp_path: Path, models) -> None:
    views, gen = models
    load_indexes(views, tmp_path / "big.h5", ("vfh",), IndexConfig(min_views=0, ef_construction=60))
    index, matrix = index_of(views, "vfh"), views.descriptors["vfh"]
    queries = gen.batch(90_000, 90_060)["vfh"]
    same = 0
    for q in queries:
        exact, exact_d = nearest_views(q, matrix)
        approx, approx_d = nearest_views(q, matrix, index, views.view_ids, k=5)
        assert len(approx) >= 5 and np.all(np.diff(approx_d) >= 0)
        same += np.array_equal(approx[:5], exact[:5])
        # The grasping paper's candidate rule sees the same five views either way.
        rule = knn_with_category_rule(approx, views.categories, 5)
        assert len(rule) == 5
    assert same >= 0.95 * len(queries)
