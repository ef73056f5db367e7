"""Train/test splits of view and scene datasets."""

from __future__ import annotations

import pytest

from kinrec.errors import InputError
from kinrec.evaluate.splits import Split, parse_split, scene_folds, view_folds


def test_parse_split():
    assert parse_split("even-odd") == Split("even-odd")
    assert parse_split("LOSO") == Split("leave-one-scene-out")
    assert parse_split("kfold:5") == Split("kfold", 5) and str(Split("kfold", 5)) == "kfold:5"
    for bad in ("kfold:1", "kfold:x", "random"):
        with pytest.raises(InputError):
            parse_split(bad)


def test_even_odd_with_unknown_objects():
    (fold,) = view_folds({"a": 5, "b": 4, "u": 3}, Split("even-odd"), {"u"})
    assert fold.train == [("a", 0), ("a", 2), ("a", 4), ("b", 0), ("b", 2)]
    assert fold.test == [("a", 1), ("a", 3), ("b", 1), ("b", 3), ("u", 1)]


@pytest.mark.parametrize("split", [Split("leave-one-out"), Split("kfold", 3)])
def test_every_view_tested_once_never_trained_with_itself(split):
    counts = {"a": 5, "b": 4, "u": 2}
    folds = view_folds(counts, split, {"u"})
    tested = [t for f in folds for t in f.test]
    assert sorted(tested) == sorted((o, i) for o, n in counts.items() for i in range(n))
    for f in folds:
        assert not set(f.train) & set(f.test)
        assert all(o != "u" for o, _ in f.train)


def test_scene_folds():
    folds = scene_folds(["s0", "s1", "s2"], Split("leave-one-scene-out"))
    assert [(f.name, f.train, f.test) for f in folds] == [("s0", [1, 2], [0]), ("s1", [0, 2], [1]),
                                                          ("s2", [0, 1], [2])]
    assert [f.test for f in scene_folds(["a", "b", "c", "d", "e"], Split("kfold", 2))] == [[0, 2, 4], [1, 3]]
    with pytest.raises(InputError, match="view datasets"):
        scene_folds(["a"], Split("even-odd"))
    with pytest.raises(InputError, match="scene datasets"):
        view_folds({"a": 2}, Split("leave-one-scene-out"))


def test_scene_files_in_natural_order(tmp_path):
    from kinrec.evaluate.splits import _scene_files

    for name in ("s10.pcd", "s2.pcd", "s1.pcd", "a.pcd"):
        (tmp_path / name).write_text("")
    assert [p.name for p in _scene_files([tmp_path])] == ["a.pcd", "s1.pcd", "s2.pcd", "s10.pcd"]
