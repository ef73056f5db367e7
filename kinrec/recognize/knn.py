"""Chi-square k-nearest-neighbour search over database descriptors, with the grasping paper's
category rule."""

from __future__ import annotations

import numpy as np

from kinrec.db.index import HistogramIndex, nearest


def nearest_views(query: np.ndarray, matrix: np.ndarray, index: HistogramIndex | None = None,
                  view_ids: np.ndarray | None = None, k: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Views ordered by chi-square distance to ``query``.

    query: (D,); matrix: (V, D). Returns (order int64, distances float64 in that order). Without an
    index: every view, an exact linear scan as the VFH tutorial's FLANN linear index
    (docs/algorithms.md). With one (databases above ``IndexConfig.min_views``, ``kinrec.db.index``):
    the head of that order, at least ``k`` views — the index's candidates re-ranked by exact
    chi-square; view_ids: (V,) the rows' ids, the index's labels.
    """
    return nearest(query, matrix, index, view_ids, k)


def knn_with_category_rule(order: np.ndarray, categories: np.ndarray, k: int = 5,
                           category_rule: bool = True) -> np.ndarray:
    """The k candidates of the grasping paper: the k nearest, except that when the first k-1 all
    share one category the k-th is the nearest view of any other category.

    order: (V,) view indices sorted by distance; categories: (V,) str. Returns (<= k,) int64.
    """
    top = list(order[:k])
    if category_rule and k >= 2 and len(order) > k - 1:
        first = categories[order[: k - 1]]
        if np.all(first == first[0]):
            other = order[k - 1:][categories[order[k - 1:]] != first[0]]
            top = list(order[: k - 1]) + ([int(other[0])] if len(other) else list(order[k - 1:k]))
    return np.asarray(top, dtype=np.int64)


def best_per_object(order: np.ndarray, names: np.ndarray, per_object: int,
                    max_objects: int) -> np.ndarray:
    """The ``per_object`` nearest views of each of the ``max_objects`` nearest objects.

    order: (V,) view indices sorted by distance; names: (V,) str. Returns int64 indices, nearest first.
    """
    seen: dict[str, int] = {}
    out = []
    for i in order:
        n = names[i]
        c = seen.get(n, 0)
        if c == 0 and len(seen) >= max_objects:
            continue
        if c < per_object:
            seen[n] = c + 1
            out.append(int(i))
        if len(seen) >= max_objects and all(v >= per_object for v in seen.values()):
            break
    return np.asarray(out, dtype=np.int64)
