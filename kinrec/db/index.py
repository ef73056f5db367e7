"""Approximate nearest-neighbour index over a database's histograms, for databases beyond ~10^5 views.

kNN in kinrec is chi-square over histograms (``kinrec.features.chi_square``), which no ANN library
indexes. The standard route (``docs/algorithms.md``) is an index over the square roots of the
histograms, where the Euclidean distance is the Hellinger distance
H^2(a, b) = sum (sqrt(a_i) - sqrt(b_i))^2, and an exact chi-square re-ranking of its top candidates.
H^2 bounds chi-square within a factor 2: with (a - b)^2 = (sqrt a - sqrt b)^2 (sqrt a + sqrt b)^2
and a + b <= (sqrt a + sqrt b)^2 <= 2 (a + b),

    H^2(a, b) <= chi2(a, b) <= 2 H^2(a, b),

so the chi-square neighbours are among the Hellinger neighbours a little further down the list, and
a few dozen candidates re-ranked exactly give the exact chi-square top 5 (recall measured in
``bench/bench_scale.py``: >= 0.99 up to 250,000 views).

The index is an HNSW graph (Malkov & Yashunin 2018) from hnswlib (the optional extra ``scale``).
hnswlib was chosen over faiss-cpu and usearch (measured in ``bench/results/scale.md``): equal recall,
query time between the two, and it keeps what a growing database needs — arbitrary integer labels
(the database's stable view ids, so the index says which views it holds) and in-place growth — in an
8 MB extension. Its labels are the view ids, so the file is self-describing: ``sync_index`` compares
them with the database and inserts the views added since; after a removal, or for a stale, foreign
or damaged file, it rebuilds. An index is never trusted without that check.

Persisted beside the database as ``<db file>.<descriptor key>.hnsw`` (e.g. ``models/demo.h5.vfh.hnsw``),
written atomically (temp file + rename). The index is a cache: recognition never depends on it being
current, only on ``sync`` having been called.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kinrec.errors import InputError
from kinrec.features import chi_square_many


@dataclass(frozen=True)
class IndexConfig:
    """When to index and how (defaults chosen on synthetic VFH databases, ``bench/bench_scale.py``)."""

    min_views: int = 20_000
    """Below this many views kNN is the exact linear scan (``chi_square_many``): there the scan takes
    about as long as an index query and is exact (crossover measured in ``bench/results/scale.md``)."""
    candidates: int = 50
    """Hellinger neighbours re-ranked by exact chi-square (at least k). 20 already gives recall@5
    >= 0.99 on the synthetic databases; 50 leaves a margin for the factor-2 gap of the bound."""
    m: int = 16
    """HNSW out-degree (hnswlib's M; 12-48 is its recommended range for this dimension)."""
    ef_construction: int = 100
    """Build-time beam width (hnswlib's examples use 100-200): build time grows linearly with it;
    100 keeps recall@5 >= 0.99 on the synthetic databases (``bench/results/scale.md``)."""
    ef_search: int = 128
    """Query-time beam width (raised to ``candidates`` when smaller, as HNSW requires ef >= k). HNSW's
    recall at a fixed width falls as the graph grows: 64 gave recall@5 0.990-0.996 at 250,000
    synthetic views (bench_scale, two runs), 128 leaves a margin at about twice the search time."""
    threads: int = 1
    """Threads for building / adding. 1 inserts in view order, so an index built in one go and one
    grown append by append (within one process) are the same graph; more threads build faster."""
    seed: int = 0
    """Seed of HNSW's random levels."""


def hellinger_embedding(hist: np.ndarray) -> np.ndarray:
    """(V, D) float32 square roots of (V, D) non-negative histograms: Euclidean = Hellinger distance."""
    return np.sqrt(np.maximum(np.asarray(hist, np.float32), 0.0))


def index_path(db_path: str | os.PathLike[str], key: str) -> Path:
    """Where the index of descriptor ``key`` of the database at ``db_path`` lives (beside it)."""
    p = Path(db_path)
    return p.with_name(f"{p.name}.{key}.hnsw")


def _hnswlib() -> Any:
    try:
        import hnswlib
    except ImportError:
        raise InputError("an approximate kNN index needs hnswlib: pip install 'kinrec[scale]'") from None
    return hnswlib


class HistogramIndex:
    """HNSW index over Hellinger-embedded histograms; labels are the database's view ids.

    Args:
        width: histogram length D; config: ``IndexConfig``.
    """

    def __init__(self, width: int, config: IndexConfig = IndexConfig(), capacity: int = 1024) -> None:
        self.width = int(width)
        self.config = config
        self._index = _hnswlib().Index(space="l2", dim=self.width)
        self._index.init_index(max_elements=max(int(capacity), 1), ef_construction=config.ef_construction,
                               M=config.m, random_seed=config.seed, allow_replace_deleted=False)

    # -- content -----------------------------------------------------------------------------

    @classmethod
    def build(cls, matrix: np.ndarray, labels: np.ndarray, config: IndexConfig = IndexConfig()) -> HistogramIndex:
        """Index the (V, D) histograms ``matrix`` under (V,) int64 ``labels`` (rows with NaN skipped)."""
        index = cls(np.shape(matrix)[1], config, capacity=len(matrix))
        index.add(matrix, labels)
        return index

    def add(self, matrix: np.ndarray, labels: np.ndarray) -> None:
        """Insert rows (in order); rows with NaN (views lacking the descriptor) are not indexed."""
        matrix = np.asarray(matrix, np.float32).reshape(-1, self.width)
        labels = np.asarray(labels, np.int64).reshape(-1)
        if len(matrix) != len(labels):
            raise ValueError(f"{len(matrix)} rows but {len(labels)} labels")
        keep = ~np.isnan(matrix).any(axis=1)
        matrix, labels = matrix[keep], labels[keep]
        if not len(matrix):
            return
        need = self._index.element_count + len(matrix)
        if need > self._index.max_elements:
            self._index.resize_index(max(need, int(1.5 * self._index.max_elements)))
        self._index.add_items(hellinger_embedding(matrix), labels.astype(np.uint64),
                              num_threads=self.config.threads)

    def labels(self) -> np.ndarray:
        """(n,) int64 sorted labels (view ids) of the indexed views."""
        return np.sort(np.asarray(self._index.get_ids_list(), np.int64))

    def vectors(self, labels: np.ndarray) -> np.ndarray:
        """(n, D) float32 stored (square-rooted) histograms of the given labels."""
        return np.asarray(self._index.get_items(np.asarray(labels, np.uint64)), np.float32).reshape(-1, self.width)

    def __len__(self) -> int:
        return int(self._index.element_count)

    # -- search ------------------------------------------------------------------------------

    def candidates(self, query: np.ndarray, n: int) -> np.ndarray:
        """(<= n,) int64 labels of the approximate Hellinger neighbours of one (D,) histogram."""
        n = min(int(n), len(self))
        if n <= 0:
            return np.zeros(0, np.int64)
        self._index.set_ef(max(self.config.ef_search, n))
        labels, _ = self._index.knn_query(hellinger_embedding(np.reshape(query, (1, -1))), k=n, num_threads=1)
        return labels[0].astype(np.int64)

    def search(self, query: np.ndarray, matrix: np.ndarray, row_of: np.ndarray, k: int
               ) -> tuple[np.ndarray, np.ndarray]:
        """The ``max(k, candidates)`` nearest views by exact chi-square among the index's candidates.

        query: (D,); matrix: (V, D) the database's histograms; row_of: (V,) int64 sorted view ids of
        the rows of ``matrix`` (label -> row by binary search). Returns (rows (C,) int64, chi-square
        distances (C,) float64), nearest first — the head of what the exact scan would order.
        """
        labels = self.candidates(query, max(int(k), self.config.candidates))
        rows = np.searchsorted(row_of, labels)
        ok = (rows < len(row_of)) & (row_of[np.minimum(rows, len(row_of) - 1)] == labels)
        rows = rows[ok]
        d = chi_square_many(query, matrix[rows])
        order = np.argsort(d, kind="stable")
        return rows[order].astype(np.int64), d[order]

    # -- files -------------------------------------------------------------------------------

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write atomically: a temp file beside ``path``, renamed over it."""
        path = Path(path)
        tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
        try:
            self._index.save_index(str(tmp))
            os.replace(tmp, path)
        finally:
            with contextlib.suppress(OSError):
                tmp.unlink()

    @classmethod
    def load(cls, path: str | os.PathLike[str], width: int, config: IndexConfig = IndexConfig()
             ) -> HistogramIndex | None:
        """The index stored at ``path``, or None when it is missing, damaged or of another width."""
        path = Path(path)
        if not path.is_file():
            return None
        if _stored_width(path) != width:
            return None  # hnswlib would load another width's file as garbage: refuse it first
        index = cls.__new__(cls)
        index.width, index.config = int(width), config
        index._index = _hnswlib().Index(space="l2", dim=int(width))
        try:
            index._index.load_index(str(path), max_elements=0)
        except (RuntimeError, ValueError, OSError, MemoryError):
            return None
        return index


def _stored_width(path: Path) -> int | None:
    """Vector length recorded in an hnswlib file's header (six little-endian uint64: level-0 offset,
    capacity, count, bytes per element, label offset, data offset), or None when unreadable."""
    try:
        with open(path, "rb") as f:
            head = np.frombuffer(f.read(48), "<u8")
    except OSError:
        return None
    if len(head) < 6 or head[4] <= head[5] or (head[4] - head[5]) % 4:
        return None
    return int((head[4] - head[5]) // 4)


def sync_index(db_path: str | os.PathLike[str] | None, key: str, matrix: np.ndarray, view_ids: np.ndarray,
               config: IndexConfig = IndexConfig(), save: bool = True) -> HistogramIndex | None:
    """The index of descriptor ``key`` for these rows, brought up to date; None below ``min_views``.

    matrix: (V, D) the database's histograms; view_ids: (V,) int64 their stable ids (ascending).
    The stored index (``index_path(db_path, key)``) is reused when every view it holds is still in
    the database with the same histogram (checked on up to 64 views spread over it); views added
    since are inserted and the file rewritten. Anything else (a view removed, another database, a
    damaged or foreign file) is rebuilt. ``db_path`` None: an in-memory index, never stored.
    """
    matrix = np.asarray(matrix, np.float32)
    view_ids = np.asarray(view_ids, np.int64)
    if len(matrix) < config.min_views:
        return None
    path = None if db_path is None else index_path(db_path, key)
    index = None if path is None else HistogramIndex.load(path, matrix.shape[1], config)
    if index is not None:
        index.config = config
        have = index.labels()
        rows = np.searchsorted(view_ids, have)
        ok = bool(np.all(rows < len(view_ids))) and np.array_equal(view_ids[np.minimum(rows, len(view_ids) - 1)], have)
        if ok and len(have):
            probe = np.unique(np.linspace(0, len(have) - 1, min(64, len(have))).astype(np.int64))
            ok = np.array_equal(index.vectors(have[probe]), hellinger_embedding(matrix[rows[probe]]))
        if not ok:
            index = None
    changed = index is None
    if index is None:
        index = HistogramIndex.build(matrix, view_ids, config)
    else:
        new = ~np.isin(view_ids, have)
        if new.any():
            index.add(matrix[new], view_ids[new])
            changed = True
    if changed and path is not None:
        with contextlib.suppress(OSError):  # a read-only folder: the index stays in memory
            index.save(path)
    return index


def nearest(query: np.ndarray, matrix: np.ndarray, index: HistogramIndex | None = None,
            view_ids: np.ndarray | None = None, k: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Views ordered by chi-square distance to ``query``: all of them (exact scan) without an index,
    else the index's re-ranked candidates (at least ``k``, nearest first).

    query: (D,); matrix: (V, D); view_ids: (V,) int64 ascending labels of the rows (needed with an
    index). Returns (rows int64, distances float64). NaN rows (views lacking the descriptor) come last
    in the exact scan and never from the index.
    """
    if index is None:
        d = chi_square_many(query, matrix)
        order = np.argsort(d, kind="stable")
        return order.astype(np.int64), d[order]
    if view_ids is None:
        raise ValueError("an index search needs the rows' view ids")
    return index.search(query, matrix, np.asarray(view_ids, np.int64), k)


def load_indexes(models: Any, db_path: str | os.PathLike[str], keys: tuple[str, ...] | list[str],
                 config: IndexConfig = IndexConfig()) -> dict[str, HistogramIndex]:
    """Bring the indexes of descriptor ``keys`` up to date for a database loaded from ``db_path`` and
    attach them to ``models`` (a ``ModelViews``) as ``models.indexes`` (key -> index), which kNN uses.

    Keys the database lacks, and every key below ``config.min_views`` views, get no index (the exact
    scan). Without hnswlib installed there is no index either, only the exact scan.
    """
    indexes: dict[str, HistogramIndex] = {}
    ids = models.view_ids
    if ids is not None and len(models) >= config.min_views and bool(np.all(np.diff(ids) > 0)):
        for key in keys:
            if key not in models.descriptors:
                continue
            try:
                index = sync_index(db_path, key, models.descriptors[key], models.view_ids, config)
            except InputError:  # hnswlib not installed: exact scan
                break
            if index is not None:
                indexes[key] = index
    models.indexes = indexes
    return indexes


def index_of(models: Any, key: str) -> HistogramIndex | None:
    """The index ``load_indexes`` attached to ``models`` for ``key``, or None (exact scan)."""
    return getattr(models, "indexes", {}).get(key)
