"""Datasets and train/test splits for evaluation.

Two kinds of dataset:
- **scene dataset**: a folder of scenes (PCD files, or whatever ``kinrec.io.find_scenes`` accepts)
  with a ground-truth file (``kinrec.io.groundtruth``). Splits: ``leave-one-scene-out``
  (each fold trains on the annotated objects of every other scene, each object's mask one view, and
  tests the held-out scene) and ``kfold:K`` (scene i in fold i mod K, scenes sorted by name).
- **view dataset**: a folder per object holding its segmented views (``*.pcd``). Views are sorted
  by file name within each object. Splits: ``even-odd`` (even positions train, odd test: the
  issues' protocol and ``../shared/reference`` section 4), ``leave-one-out`` (every view tested
  against all others), ``kfold:K`` (position i of each object in fold i mod K).

Objects named in ``unknown`` never train; their test views (same positions as a known object's)
count as unknown objects.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from kinrec.errors import InputError

SCENE_SPLITS = ("leave-one-scene-out", "kfold:K")
VIEW_SPLITS = ("even-odd", "leave-one-out", "kfold:K")
_ALIASES = {"loso": "leave-one-scene-out", "evenodd": "even-odd", "loo": "leave-one-out",
            "even_odd": "even-odd", "leave_one_out": "leave-one-out",
            "leave_one_scene_out": "leave-one-scene-out"}


@dataclass(frozen=True)
class Split:
    """A parsed ``--split``: kind in {even-odd, leave-one-out, leave-one-scene-out, kfold}; k for kfold."""

    kind: str
    k: int = 0

    def __str__(self) -> str:
        return f"kfold:{self.k}" if self.kind == "kfold" else self.kind


def parse_split(text: str) -> Split:
    """``even-odd``, ``leave-one-out``, ``leave-one-scene-out`` (``loso``) or ``kfold:K`` (K >= 2)."""
    t = _ALIASES.get(text.strip().lower(), text.strip().lower())
    if t in ("even-odd", "leave-one-out", "leave-one-scene-out"):
        return Split(t)
    if t.startswith("kfold:") or t.startswith("kfold="):
        try:
            k = int(t[6:])
        except ValueError:
            k = 0
        if k < 2:
            raise InputError(f"--split {text!r}: K must be an integer >= 2, e.g. kfold:5")
        return Split("kfold", k)
    raise InputError(f"unknown --split {text!r}; choose one of even-odd, leave-one-out, "
                     "leave-one-scene-out, kfold:K")


@dataclass
class Fold:
    """One train/test fold: ``train`` and ``test`` are item keys (views: (object, position);
    scenes: scene index)."""

    name: str
    train: list = field(default_factory=list)
    test: list = field(default_factory=list)


def view_folds(counts: dict[str, int], split: Split, unknown: set[str] | frozenset[str] = frozenset()
               ) -> list[Fold]:
    """Folds over a view dataset with ``counts[object]`` views per object (positions 0..n-1, the
    views sorted by file name). Objects in ``unknown`` are tested (at their test positions) and never
    trained on."""
    items = [(name, i) for name in sorted(counts) for i in range(counts[name])]
    trainable = (lambda it: it[0] not in unknown)
    if split.kind == "even-odd":
        return [Fold("even-odd", train=[it for it in items if it[1] % 2 == 0 and trainable(it)],
                     test=[it for it in items if it[1] % 2 == 1])]
    if split.kind == "leave-one-out":
        return [Fold(f"{it[0]}#{it[1]}", train=[o for o in items if o != it and trainable(o)], test=[it])
                for it in items]
    if split.kind == "kfold":
        return [Fold(f"fold{f}", train=[it for it in items if it[1] % split.k != f and trainable(it)],
                     test=[it for it in items if it[1] % split.k == f])
                for f in range(split.k)]
    raise InputError(f"--split {split} is for scene datasets; a view dataset takes "
                     f"{', '.join(VIEW_SPLITS)}")


def scene_folds(stems: list[str], split: Split) -> list[Fold]:
    """Folds over a scene dataset (scene indices into ``stems``, which is in dataset order)."""
    n = len(stems)
    if split.kind == "leave-one-scene-out":
        return [Fold(stems[i], train=[j for j in range(n) if j != i], test=[i]) for i in range(n)]
    if split.kind == "kfold":
        return [Fold(f"fold{f}", train=[j for j in range(n) if j % split.k != f],
                     test=[j for j in range(n) if j % split.k == f]) for f in range(split.k)]
    raise InputError(f"--split {split} is for view datasets; a scene dataset takes "
                     f"{', '.join(SCENE_SPLITS)}")


# ---------------------------------------------------------------------------------------------------
# Datasets on disk


@dataclass
class ViewDataset:
    """A folder per object, each with its views (sorted by file name)."""

    root: Path
    objects: dict[str, list[Path]]

    @property
    def counts(self) -> dict[str, int]:
        return {k: len(v) for k, v in self.objects.items()}


@dataclass
class SceneDataset:
    """Scene files (dataset order) of a folder, with the ground truth path when found."""

    root: Path
    scenes: list[Path]
    groundtruth: Path | None


def _scene_files(paths: list[Path]) -> list[Path]:
    from kinrec.io import find_scenes

    # frame_2 before frame_10: sequences are voted in order.
    return sorted((Path(s) for s in find_scenes(paths)), key=_natural)


def _natural(path: Path) -> tuple:
    """Sort key: folder, then the name with digit runs compared as numbers (learn2 before learn10)."""
    import re

    return (str(path.parent), *((0, int(t), "") if t.isdigit() else (1, 0, t)
                                for t in re.split(r"(\d+)", path.name)))


def is_view_dataset(root: Path) -> bool:
    """A folder with no scene file of its own and sub-folders holding ``*.pcd`` files."""
    if not root.is_dir() or any(root.glob("*.pcd")):
        return False
    return any(any(d.glob("*.pcd")) for d in root.iterdir() if d.is_dir())


def open_view_dataset(root: Path) -> ViewDataset:
    """The object folders of a view dataset, views sorted by file name. Files named ``*_vfh.pcd``
    (stored descriptors, not views) are left out here; others without x y z are skipped when read."""
    objects = {}
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        views = sorted(p for p in d.glob("*.pcd") if not p.stem.endswith("_vfh"))
        if views:
            objects[d.name] = views
    if not objects:
        raise InputError("no object folders with *.pcd views", root)
    return ViewDataset(root=root, objects=objects)


def open_scene_dataset(root: Path, groundtruth: Path | None = None) -> SceneDataset:
    """The scenes of a folder (or one scene file) and their ground-truth file (see
    ``find_groundtruth``)."""
    from kinrec.io.groundtruth import find_groundtruth

    if not root.exists():
        raise InputError("dataset not found", root)
    scenes = _scene_files([root])
    if not scenes:
        raise InputError("no scenes (*.pcd) and no object folders with views", root)
    return SceneDataset(root=root, scenes=scenes, groundtruth=find_groundtruth(root, groundtruth))
