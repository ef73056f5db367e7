"""kNN candidate rules of the grasping paper."""

from __future__ import annotations

import numpy as np

from kinrec.recognize.knn import best_per_object, knn_with_category_rule, nearest_views


def test_nearest_views_orders_by_chi_square() -> None:
    rng = np.random.default_rng(0)
    matrix = rng.random((50, 308)).astype(np.float32)
    q = matrix[17] + 0.001
    order, dist = nearest_views(q, matrix)
    assert order[0] == 17
    assert np.all(np.diff(dist) >= 0)
    a, b = q.astype(np.float64), matrix[order[5]].astype(np.float64)
    s = a + b
    expected = np.sum(np.where(s > 0, (a - b) ** 2 / np.where(s > 0, s, 1), 0))
    assert abs(dist[5] - expected) < 1e-3 * max(expected, 1)


def test_category_rule_swaps_fifth_for_another_category() -> None:
    order = np.arange(8)
    cats = np.array(["can", "can", "can", "can", "can", "box", "can", "mug"])
    top = knn_with_category_rule(order, cats, k=5)
    assert list(top) == [0, 1, 2, 3, 5]
    # Mixed categories in the first four: plain kNN.
    cats2 = np.array(["can", "box", "can", "can", "can", "mug", "can", "can"])
    assert list(knn_with_category_rule(order, cats2, k=5)) == [0, 1, 2, 3, 4]
    assert list(knn_with_category_rule(order, cats, k=5, category_rule=False)) == [0, 1, 2, 3, 4]


def test_best_per_object_limits_views_and_objects() -> None:
    names = np.array(["a", "a", "a", "b", "a", "c", "b", "d"])
    order = np.arange(8)
    got = best_per_object(order, names, per_object=2, max_objects=2)
    assert list(got) == [0, 1, 3, 6]
