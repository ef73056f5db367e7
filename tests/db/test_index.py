"""The approximate kNN index (kinrec.db.index): the Hellinger bound, recall of the exact chi-square
neighbours, persistence, and growth by appends."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from kinrec.db.index import HistogramIndex, IndexConfig, hellinger_embedding, index_path, nearest, sync_index
from kinrec.db.synthetic import SyntheticViews, load_reference_seeds
from kinrec.features import chi_square, chi_square_many

pytest.importorskip("hnswlib", reason="the index needs the optional extra kinrec[scale] (hnswlib)")

ALWAYS = IndexConfig(min_views=0, ef_construction=100)  # index even the small test sets, quickly


@pytest.fixture(scope="module")
def histograms(reference_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """2,000 database views and 150 query views (new views of the same objects), synthetic VFHs made
    from PCL's reference VFHs of the 8 vfh_views objects (30 synthetic objects)."""
    gen = SyntheticViews(load_reference_seeds(reference_dir / "vfh_views"), n_objects=30, seed=3)
    return gen.batch(0, 2000)["vfh"], gen.batch(50_000, 50_150)["vfh"]


def _top5(query: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    return np.argsort(chi_square_many(query, matrix), kind="stable")[:5]


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, 12, elements=st.floats(0, 100)), arrays(np.float64, 12, elements=st.floats(0, 100)))
def test_hellinger_bounds_chi_square(a: np.ndarray, b: np.ndarray) -> None:
    h2 = float(((hellinger_embedding(a[None]) - hellinger_embedding(b[None])) ** 2).sum())
    chi2 = chi_square(a, b)
    assert h2 <= chi2 * (1 + 1e-4) + 1e-4
    assert chi2 <= 2 * h2 * (1 + 1e-4) + 1e-4


def test_recall_of_exact_chi_square_neighbours(histograms: tuple[np.ndarray, np.ndarray]) -> None:
    matrix, queries = histograms
    ids = np.arange(len(matrix), dtype=np.int64)
    index = HistogramIndex.build(matrix, ids, ALWAYS)
    hits = 0
    for q in queries:
        rows, dists = nearest(q, matrix, index, ids, k=5)
        assert len(rows) == ALWAYS.candidates
        assert np.all(np.diff(dists) >= 0)
        np.testing.assert_allclose(dists, chi_square_many(q, matrix[rows]))
        hits += len(set(rows[:5].tolist()) & set(_top5(q, matrix).tolist()))
    assert hits / (5 * len(queries)) >= 0.99


def test_exact_scan_without_index_orders_every_view(histograms: tuple[np.ndarray, np.ndarray]) -> None:
    matrix, queries = histograms
    rows, dists = nearest(queries[0], matrix)
    assert sorted(rows.tolist()) == list(range(len(matrix)))
    np.testing.assert_array_equal(rows[:5], _top5(queries[0], matrix))


def test_persistence_round_trip(tmp_path: Path, histograms: tuple[np.ndarray, np.ndarray]) -> None:
    matrix, queries = histograms
    ids = np.arange(100, 100 + len(matrix), dtype=np.int64)  # labels are view ids, not rows
    index = HistogramIndex.build(matrix, ids, ALWAYS)
    path = tmp_path / "db.h5.vfh.hnsw"
    index.save(path)
    back = HistogramIndex.load(path, matrix.shape[1], ALWAYS)
    assert back is not None
    np.testing.assert_array_equal(back.labels(), ids)
    for q in queries[:30]:
        np.testing.assert_array_equal(back.candidates(q, 20), index.candidates(q, 20))
    assert not list(tmp_path.glob("*.tmp-*"))


def test_grown_in_process_equals_one_build(histograms: tuple[np.ndarray, np.ndarray]) -> None:
    """One thread inserts in view order: appends of 1,200 + 500 + 300 views give the very graph
    that one build of the 2,000 gives (same candidates, in the same order, for every query)."""
    matrix, queries = histograms
    ids = np.arange(len(matrix), dtype=np.int64)
    whole = HistogramIndex.build(matrix, ids, ALWAYS)
    grown = HistogramIndex(matrix.shape[1], ALWAYS, capacity=10)  # resized on the way
    for lo, hi in ((0, 1200), (1200, 1700), (1700, 2000)):
        grown.add(matrix[lo:hi], ids[lo:hi])
    np.testing.assert_array_equal(grown.labels(), ids)
    for q in queries:
        np.testing.assert_array_equal(grown.candidates(q, 50), whole.candidates(q, 50))


def test_sync_after_append_equals_a_rebuild(tmp_path: Path, histograms: tuple[np.ndarray, np.ndarray]) -> None:
    """Stored, reloaded and updated on append: it holds the same views as a rebuild and finds the same
    chi-square neighbours (HNSW's random levels restart on load, so the graphs differ slightly)."""
    matrix, queries = histograms
    ids = np.arange(len(matrix), dtype=np.int64)
    db = tmp_path / "models.h5"
    first = sync_index(db, "vfh", matrix[:1200], ids[:1200], ALWAYS)
    assert first is not None and index_path(db, "vfh").is_file()
    updated = sync_index(db, "vfh", matrix, ids, ALWAYS)
    rebuilt = HistogramIndex.build(matrix, ids, ALWAYS)
    np.testing.assert_array_equal(updated.labels(), rebuilt.labels())
    reloaded = HistogramIndex.load(index_path(db, "vfh"), matrix.shape[1], ALWAYS)
    np.testing.assert_array_equal(reloaded.labels(), ids)  # the update was written back
    same = 0
    for q in queries:
        a, _ = nearest(q, matrix, updated, ids, k=5)
        b, _ = nearest(q, matrix, rebuilt, ids, k=5)
        same += np.array_equal(a[:5], b[:5])
        assert len(set(a[:5].tolist()) & set(_top5(q, matrix).tolist())) >= 4
    assert same >= 0.98 * len(queries)


def test_sync_rebuilds_what_it_cannot_trust(tmp_path: Path, histograms: tuple[np.ndarray, np.ndarray]) -> None:
    matrix, _ = histograms
    matrix, ids = matrix[:600], np.arange(600, dtype=np.int64)
    db = tmp_path / "models.h5"
    path = index_path(db, "vfh")
    sync_index(db, "vfh", matrix, ids, ALWAYS)
    # A view removed: rebuilt without it.
    keep = ids != 17
    again = sync_index(db, "vfh", matrix[keep], ids[keep], ALWAYS)
    np.testing.assert_array_equal(again.labels(), ids[keep])
    # Another database with the same ids: its histograms differ, so rebuilt from it.
    other = matrix[::-1].copy()
    swapped = sync_index(db, "vfh", other, ids, ALWAYS)
    np.testing.assert_array_equal(swapped.vectors(ids[:5]), hellinger_embedding(other[:5]))
    # A damaged file or one of another width is not loaded; sync rebuilds over it.
    path.write_bytes(path.read_bytes()[:1000])
    assert HistogramIndex.load(path, matrix.shape[1]) is None
    sync_index(db, "vfh", matrix, ids, ALWAYS)
    assert HistogramIndex.load(path, matrix.shape[1] + 1) is None
    assert HistogramIndex.load(path, matrix.shape[1]) is not None


def test_no_index_below_min_views(tmp_path: Path, histograms: tuple[np.ndarray, np.ndarray]) -> None:
    matrix, _ = histograms
    db = tmp_path / "models.h5"
    assert sync_index(db, "vfh", matrix, np.arange(len(matrix)), IndexConfig(min_views=len(matrix) + 1)) is None
    assert not index_path(db, "vfh").exists()


def test_rows_lacking_the_descriptor_are_not_indexed(histograms: tuple[np.ndarray, np.ndarray]) -> None:
    matrix, queries = histograms
    matrix = matrix[:500].copy()
    matrix[::7] = np.nan  # stored before the key existed
    ids = np.arange(len(matrix), dtype=np.int64)
    index = HistogramIndex.build(matrix, ids, ALWAYS)
    np.testing.assert_array_equal(index.labels(), ids[~np.isnan(matrix).any(axis=1)])
    rows, dists = nearest(queries[0], matrix, index, ids, k=5)
    assert np.isfinite(dists).all() and not np.any(rows % 7 == 0)
