"""Walking training datasets (for ``kinrec train``): which views belong to which object.

Two layouts are recognised under ``dataset_dir``:

(a) one folder per object holding its views (PCDs, RGB-D pairs or Washington crops), e.g. PCL's VFH
    tutorial data ``vfh_views/<object>/*_nxyz.pcd``. The object's name is the folder's name; an
    optional ``object.json`` (or ``meta.json``) in the folder gives ``category``, ``color`` and a
    free-form ``meta`` object; without one the category is the name. ``dataset_dir`` may itself be
    such a folder (views directly in it, or in ``rgb/`` + ``depth/``).
(b) the Washington RGB-D Object Dataset, ``<category>/<instance>/<view files>``: category is the
    top folder, name the instance folder (an ``object.json`` in the instance folder still wins).

Views are sorted by file name within each object, objects by folder path. PCDs without ``x y z`` (the
``*_vfh.pcd`` descriptor files beside PCL's views) and images whose partner files are missing are
not views: they are returned in ``skipped`` with the reason, so ``train`` can say what it left out.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from kinrec.errors import InputError
from kinrec.frame import Frame
from kinrec.io._scan import FrameKind, SkippedFile, scan_folder
from kinrec.io.naming import FOLDER_PAIRS, is_pair_or_aux_folder
from kinrec.io.textfiles import parse_json, read_text

META_FILE_NAMES = ("object.json", "meta.json")

__all__ = ["META_FILE_NAMES", "ObjectMeta", "SkippedFile", "ViewSource", "ViewSourceList",
           "iter_view_sources", "read_object_meta"]


@dataclass(frozen=True)
class ViewSource:
    """One training view of one object.

    Attributes:
        name: the object (instance) name, e.g. ``000.580.67`` or ``apple_1``.
        category: its category (``box``, ``apple``, ...).
        color: the object's colour as written in its meta file (e.g. ``"red"``), or None.
        path: the view's file: the PCD, the colour PNG of an RGB-D pair, or a Washington ``*_crop.png``.
        kind: ``"pcd"``, ``"rgbd"`` or ``"washington"``.
        index: position of the view within its object (0-based, file-name order).
        meta: the meta file's free-form ``meta`` object ({} when none).
    """

    name: str
    category: str
    color: str | None
    path: Path
    kind: FrameKind
    index: int = 0
    meta: dict = field(default_factory=dict, compare=False)

    def load(self, *, depth_scale: float | None = None, drop_nan: bool = False, **options: Any) -> Frame:
        """Read the view (``kinrec.io.load_frame``; ``options``: its ``intrinsics``, ``camera``, ``strict``)."""
        from kinrec.io import load_frame

        return load_frame(self.path, depth_scale=depth_scale, drop_nan=drop_nan, **options)


class ViewSourceList(list[ViewSource]):
    """A list of ``ViewSource`` that also carries ``skipped``: the files left out, with reasons."""

    def __init__(self, views: list[ViewSource] | None = None, skipped: list[SkippedFile] | None = None
                 ) -> None:
        super().__init__(views or [])
        self.skipped: list[SkippedFile] = list(skipped or [])


@dataclass(frozen=True)
class ObjectMeta:
    """An object folder's ``object.json`` / ``meta.json``."""

    category: str | None = None
    color: str | None = None
    meta: dict = field(default_factory=dict)
    source: Path | None = None


def read_object_meta(folder: str | Path) -> ObjectMeta:
    """The object meta file in ``folder`` (first of ``META_FILE_NAMES``), or an empty ``ObjectMeta``.

    Raises ``InputError`` naming the file when it is not JSON or its keys have the wrong types.
    """
    folder = Path(folder)
    path = next((folder / n for n in META_FILE_NAMES if (folder / n).is_file()), None)
    if path is None:
        return ObjectMeta()
    obj = parse_json(read_text(path, "object meta file", 1 << 20), path, "object meta file")
    if not isinstance(obj, dict):
        raise InputError("object meta file must hold a JSON object", path)
    for key in ("category", "color"):
        if obj.get(key) is not None and not isinstance(obj[key], str):
            raise InputError(f"object meta file: {key} must be a string, got {obj[key]!r}", path)
    meta = obj.get("meta") or {}
    if not isinstance(meta, dict):
        raise InputError("object meta file: meta must be a JSON object", path)
    return ObjectMeta(category=obj.get("category") or None, color=obj.get("color") or None, meta=meta,
                      source=path)


def _subfolders(folder: Path) -> list[Path]:
    """Visible subfolders, without the ``rgb/`` + ``depth/`` pair folders (they belong to ``folder``)."""
    return sorted(p for p in folder.iterdir()
                  if p.is_dir() and not p.name.startswith(".") and not is_pair_or_aux_folder(p))


def _holds_views(folder: Path) -> bool:
    """Whether ``folder`` directly holds frame files (by extension: cheap, no file is opened)."""
    if any(all((folder / f).is_dir() for f in pair) for pair in FOLDER_PAIRS):
        return True
    return any(p.suffix.lower() in (".pcd", ".png") for p in folder.iterdir() if p.is_file())


def iter_view_sources(dataset_dir: str | Path) -> ViewSourceList:
    """All training views under ``dataset_dir`` (layouts: module doc), objects and views sorted.

    Returns a ``ViewSourceList`` (a list of ``ViewSource``) whose ``skipped`` lists the files that
    are not views (descriptor PCDs, images without partner files) with the reason for each.
    Raises ``InputError`` when ``dataset_dir`` is not a folder, holds no view, or a meta file is bad.
    """
    root = Path(dataset_dir)
    if not root.is_dir():
        raise InputError("dataset folder not found" if not root.exists() else "not a folder", root)
    # (object folder, category from the layout or None)
    objects: list[tuple[Path, str | None]] = []
    if _holds_views(root):
        objects.append((root, None))
    for sub in _subfolders(root):
        if _holds_views(sub):
            objects.append((sub, None))
            continue
        for instance in _subfolders(sub):
            if _holds_views(instance):
                objects.append((instance, sub.name))  # Washington: category/instance/

    views: list[ViewSource] = []
    skipped: list[SkippedFile] = []
    for folder, layout_category in objects:
        entries, left_out = scan_folder(folder)
        skipped += left_out
        if not entries:
            continue
        meta = read_object_meta(folder)
        name = folder.name
        category = meta.category or layout_category
        if category is None:
            # An instance folder of the Washington dataset given directly: apple/apple_1 -> apple.
            parent = folder.parent.name
            is_instance = re.fullmatch(re.escape(parent) + r"_\d+", name) is not None
            category = parent if is_instance and all(k == "washington" for _, k in entries) else name
        for index, (path, kind) in enumerate(entries):
            views.append(ViewSource(name=name, category=category, color=meta.color, path=path, kind=kind,
                                    index=index, meta=dict(meta.meta)))
    if not views:
        why = ""
        if skipped:
            plural = "s" if len(skipped) > 1 else ""
            why = f" ({len(skipped)} file{plural} skipped, e.g. {skipped[0].path.name}: {skipped[0].reason})"
        raise InputError("no object views found: expected one folder per object holding .pcd views or "
                         f"RGB-D .png pairs, or Washington-style category/instance/ folders{why}", root)
    return ViewSourceList(views, skipped)
