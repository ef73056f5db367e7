"""Ground truth of annotated scenes: which objects a scene holds, where, and under which name.

The format (documented in ``docs/groundtruth.md``) is one JSON file per dataset::

    {"scenes": {"<scene file stem>": {
        "objects": [{"name": str, "category": str?, "mask_labels": [int]?, "mask": "file.png"?,
                     "bbox": [x0, y0, x1, y1]?,
                     "centroid": [x, y, z]?, "pose": 4x4?, "visibility": "full|partial|heavy"?,
                     "support": str?}],
        "unknown": [<objects in the same form that no model should know>]?,
        "table_labels": [int]?}}}

``mask_labels`` are values of the scene PCD's ``label`` field that together form the object (the
mOSD convention: label // 10 is the object, 1-9 the table), or of an RGB-D frame's instance-label
PNG (``kinrec.io.masks``); ``mask`` is a mask PNG of the object, relative to the file; an object with
only a ``bbox`` is located by it, or, when ``gt_objects`` is given a segmentation, is the segmented
object inside the box.
``load_groundtruth`` validates the whole file and raises ``InputError`` naming the file and the JSON
path of the first problem; ``gt_objects`` turns one scene's annotations into point indices, pixel
masks and centroids of a loaded ``Frame``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from kinrec.errors import InputError
from kinrec.frame import Frame

VISIBILITIES = ("full", "partial", "heavy")
GROUNDTRUTH_NAME = "groundtruth.json"
_OBJECT_KEYS = {"name", "category", "mask_labels", "bbox", "centroid", "pose", "visibility", "support",
                "color", "mask"}


@dataclass(frozen=True)
class ObjectAnnotation:
    """One annotated object of a scene, as written in the file.

    Attributes:
        name: instance name (the same physical object has the same name in every scene).
        category: geometric class ("" when not given); color: colour class ("" when not given).
        mask_labels: values of the scene's ``label`` field forming the object, or None.
        bbox: (x0, y0, x1, y1) inclusive pixel box, or None.
        centroid: (x, y, z) metres in the camera frame, or None.
        pose: (4, 4) float64 model -> camera transform, or None.
        visibility: "full", "partial", "heavy" or "" (not given); support: e.g. "table", "stacked".
        extra: any other keys of the object, kept as read.
        mask_file: a mask PNG of the object (``mask``, relative to the ground-truth file), or None.
    """

    name: str
    category: str = ""
    color: str = ""
    mask_labels: tuple[int, ...] | None = None
    bbox: tuple[float, float, float, float] | None = None
    centroid: tuple[float, float, float] | None = None
    pose: np.ndarray | None = field(default=None, compare=False)
    visibility: str = ""
    support: str = ""
    extra: dict[str, Any] = field(default_factory=dict, compare=False)
    mask_file: Path | None = None


@dataclass
class SceneGroundTruth:
    """The annotations of one scene (key = the scene file's stem, e.g. ``learn3``).

    Attributes:
        objects: objects a model may know, in file order.
        unknown: objects present that no model should know (a recogniser should call them unknown).
        table_labels: ``label`` values of the supporting table(s), or None.
        extra: any other keys of the scene, kept as read.
    """

    stem: str
    objects: list[ObjectAnnotation]
    unknown: list[ObjectAnnotation] = field(default_factory=list)
    table_labels: tuple[int, ...] | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def all_objects(self) -> list[tuple[ObjectAnnotation, bool]]:
        """(annotation, listed_unknown) for every object, ``objects`` first."""
        return [(o, False) for o in self.objects] + [(o, True) for o in self.unknown]


@dataclass
class GroundTruth:
    """A whole ground-truth file: scenes by stem, plus the file's other top-level keys."""

    scenes: dict[str, SceneGroundTruth]
    path: Path | None = None
    label_field: str = "label"
    meta: dict[str, Any] = field(default_factory=dict)

    def __contains__(self, stem: str) -> bool:
        return stem in self.scenes

    def __len__(self) -> int:
        return len(self.scenes)

    def scene(self, stem_or_path: str | Path) -> SceneGroundTruth | None:
        """The scene whose key is ``stem_or_path``, its file stem, or its RGB-D frame stem
        (``kinrec.io.naming.frame_stem``: ``000002`` for ``000002-color.png``), or None."""
        key = str(stem_or_path)
        if key in self.scenes:
            return self.scenes[key]
        if Path(key).stem in self.scenes:
            return self.scenes[Path(key).stem]
        # An RGB-D frame's name: "000002-color.png" (or the stem "000002-color") is frame "000002".
        from kinrec.io.naming import frame_stem

        path = Path(key)
        image = path if path.suffix.lower() == ".png" else path.with_name(path.name + ".png")
        return self.scenes.get(frame_stem(image))

    @property
    def names(self) -> list[str]:
        """Every distinct object name of ``objects`` lists (not ``unknown``), sorted."""
        return sorted({o.name for s in self.scenes.values() for o in s.objects})

    def categories(self) -> dict[str, str]:
        """name -> category (the first non-empty one seen)."""
        out: dict[str, str] = {}
        for s in self.scenes.values():
            for o, _ in s.all_objects:
                if o.category and not out.get(o.name):
                    out[o.name] = o.category
        return out


@dataclass
class GTObject:
    """One ground-truth object located in a loaded frame.

    Attributes:
        name, category, color, visibility, support: from the annotation.
        indices: (K,) int64 indices into the frame of the object's finite points (from
            ``mask_labels``), or None when the annotation has no mask.
        mask: (H, W) bool pixel mask for organised frames (finite points only), else None.
        bbox: (u0, v0, u1, v1) inclusive pixel box: the annotation's, else the mask's, else None.
        centroid: (3,) float64 metres: the annotation's, else the mean of the masked points, else None.
        pose: (4, 4) float64 or None.
        listed_unknown: True when the file lists it under ``unknown``.
        annotation: what the file says.
    """

    name: str
    category: str
    color: str
    visibility: str
    support: str
    indices: np.ndarray | None
    mask: np.ndarray | None
    bbox: tuple[float, float, float, float] | None
    centroid: np.ndarray | None
    pose: np.ndarray | None
    listed_unknown: bool
    annotation: ObjectAnnotation

    @property
    def n_points(self) -> int:
        return 0 if self.indices is None else len(self.indices)

    @property
    def distance_m(self) -> float | None:
        """Euclidean distance of the centroid from the sensor (m), or None."""
        return None if self.centroid is None else float(np.linalg.norm(self.centroid))


# ---------------------------------------------------------------------------------------------------
# Loading and validation


class _Checker:
    """Validates one JSON document, naming the file and the JSON path of each problem."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, where: str, problem: str) -> InputError:
        return InputError(f"ground truth {where}: {problem}", self.path)

    def string(self, value: Any, where: str, *, empty_ok: bool = True) -> str:
        if not isinstance(value, str):
            raise self.fail(where, f"expected a string, got {_kind(value)}")
        if not empty_ok and not value.strip():
            raise self.fail(where, "must not be empty")
        return value

    def number(self, value: Any, where: str) -> float:
        try:  # float() of an integer like 10**400 overflows
            number = float(value) if isinstance(value, int | float) and not isinstance(value, bool) else math.nan
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            raise self.fail(where, f"expected a finite number, got {_short(value)}")
        return number

    def int_list(self, value: Any, where: str) -> tuple[int, ...]:
        if not isinstance(value, list):
            raise self.fail(where, f"expected a list of integers, got {_kind(value)}")
        out = []
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, int) or not -2**31 <= v < 2**31:
                raise self.fail(f"{where}[{i}]", f"expected a 32-bit integer, got {_short(v)}")
            out.append(int(v))
        return tuple(out)

    def numbers(self, value: Any, where: str, n: int) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != n:
            raise self.fail(where, f"expected a list of {n} numbers, got {_short(value)}")
        return tuple(self.number(v, f"{where}[{i}]") for i, v in enumerate(value))

    def pose(self, value: Any, where: str) -> np.ndarray:
        if isinstance(value, list) and len(value) == 16 and not any(isinstance(v, list) for v in value):
            rows = [value[i * 4:(i + 1) * 4] for i in range(4)]  # row-major flat 4x4
        elif isinstance(value, list) and len(value) == 4:
            rows = value
        else:
            raise self.fail(where, f"expected a 4x4 matrix (4 rows of 4 numbers), got {_short(value)}")
        m = np.array([self.numbers(r, f"{where}[{i}]", 4) for i, r in enumerate(rows)], dtype=np.float64)
        if not np.allclose(m[3], [0, 0, 0, 1], atol=1e-6):
            raise self.fail(where, f"last row must be [0, 0, 0, 1], got {m[3].tolist()}")
        r = m[:3, :3]
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-3) or np.linalg.det(r) < 0:
            raise self.fail(where, "rotation part is not a rotation matrix (R Rᵀ != I or det < 0)")
        return m

    def annotation(self, value: Any, where: str) -> ObjectAnnotation:
        if not isinstance(value, dict):
            raise self.fail(where, f"expected an object {{\"name\": ...}}, got {_kind(value)}")
        if "name" not in value:
            raise self.fail(where, "object has no \"name\"")
        name = self.string(value["name"], f"{where}.name", empty_ok=False)
        text = {k: self.string(value[k], f"{where}.{k}") for k in ("category", "color", "support")
                if value.get(k) is not None}
        mask_labels = bbox = centroid = pose = None
        if value.get("mask_labels") is not None:
            mask_labels = self.int_list(value["mask_labels"], f"{where}.mask_labels")
            if not mask_labels:
                raise self.fail(f"{where}.mask_labels", "must list at least one label")
        if value.get("bbox") is not None:
            bbox = self.numbers(value["bbox"], f"{where}.bbox", 4)
            if bbox[2] < bbox[0] or bbox[3] < bbox[1]:
                raise self.fail(f"{where}.bbox", f"expected [x0, y0, x1, y1] with x0 <= x1, y0 <= y1, "
                                                 f"got {list(bbox)}")
        mask_file = None
        if value.get("mask") is not None:
            mask_file = self.path.parent / self.string(value["mask"], f"{where}.mask", empty_ok=False)
            if not mask_file.is_file():
                raise self.fail(f"{where}.mask", f"mask image {mask_file} not found")
        if value.get("centroid") is not None:
            centroid = self.numbers(value["centroid"], f"{where}.centroid", 3)
        if value.get("pose") is not None:
            pose = self.pose(value["pose"], f"{where}.pose")
        visibility = ""
        if value.get("visibility") is not None:
            visibility = self.string(value["visibility"], f"{where}.visibility")
            if visibility not in VISIBILITIES:
                raise self.fail(f"{where}.visibility",
                                f"expected one of {', '.join(VISIBILITIES)}, got {visibility!r}")
        return ObjectAnnotation(
            name=name, category=text.get("category", ""), color=text.get("color", ""),
            mask_labels=mask_labels, bbox=bbox, centroid=centroid, pose=pose, visibility=visibility,
            support=text.get("support", ""), mask_file=mask_file,
            extra={k: v for k, v in value.items() if k not in _OBJECT_KEYS})

    def scene(self, stem: str, value: Any, where: str) -> SceneGroundTruth:
        if not isinstance(value, dict):
            raise self.fail(where, f"expected an object {{\"objects\": [...]}}, got {_kind(value)}")
        if "objects" not in value:
            raise self.fail(where, "scene has no \"objects\" list")
        lists: dict[str, list[ObjectAnnotation]] = {}
        for key in ("objects", "unknown"):
            items = value.get(key)
            if items is None and key == "unknown":
                items = []
            if not isinstance(items, list):
                raise self.fail(f"{where}.{key}", f"expected a list, got {_kind(items)}")
            lists[key] = [self.annotation(o, f"{where}.{key}[{i}]") for i, o in enumerate(items)]
        table = None
        if value.get("table_labels") is not None:
            table = self.int_list(value["table_labels"], f"{where}.table_labels")
        self._check_labels_disjoint(lists, table, where)
        return SceneGroundTruth(stem=stem, objects=lists["objects"], unknown=lists["unknown"],
                                table_labels=table,
                                extra={k: v for k, v in value.items()
                                       if k not in ("objects", "unknown", "table_labels")})

    def _check_labels_disjoint(self, lists: dict[str, list[ObjectAnnotation]],
                               table: tuple[int, ...] | None, where: str) -> None:
        # A label value can belong to one object only, or a point would be in two objects.
        owner: dict[int, str] = {lab: f"{where}.table_labels" for lab in (table or ())}
        for key, objs in lists.items():
            for i, o in enumerate(objs):
                for lab in o.mask_labels or ():
                    here = f"{where}.{key}[{i}].mask_labels"
                    if lab in owner and owner[lab] != here:
                        raise self.fail(here, f"label {lab} is also used by {owner[lab]}")
                    owner[lab] = here


def _kind(value: Any) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null",
            int: "a number", float: "a number"}.get(type(value), type(value).__name__)


def _short(value: Any) -> str:
    text = json.dumps(value) if not isinstance(value, np.ndarray) else str(value)
    return text if len(text) <= 60 else text[:57] + "..."


def parse_groundtruth(data: Any, path: str | Path = "<ground truth>") -> GroundTruth:
    """Validate an already-parsed JSON document (see ``load_groundtruth``)."""
    check = _Checker(Path(path))
    if not isinstance(data, dict):
        raise check.fail("(top level)", f"expected an object {{\"scenes\": {{...}}}}, got {_kind(data)}")
    if "scenes" not in data:
        raise check.fail("(top level)", "has no \"scenes\" object")
    scenes = data["scenes"]
    if not isinstance(scenes, dict):
        raise check.fail("scenes", f"expected an object keyed by scene file stem, got {_kind(scenes)}")
    label_field = data.get("label_field", "label")
    check.string(label_field, "label_field", empty_ok=False)
    parsed = {str(stem): check.scene(str(stem), value, f"scenes.{stem}") for stem, value in scenes.items()}
    meta = {k: v for k, v in data.items() if k not in ("scenes", "label_field")}
    return GroundTruth(scenes=parsed, path=Path(path), label_field=label_field, meta=meta)


def load_groundtruth(path: str | Path) -> GroundTruth:
    """Read and validate a ground-truth JSON file.

    Raises ``InputError`` (file + JSON path, e.g. ``scenes.learn3.objects[1].bbox``) on the first
    problem: missing file, invalid JSON, wrong types, a bbox with x1 < x0, a pose that is not rigid,
    an unknown visibility, a label value claimed by two objects.
    """
    from kinrec.io.textfiles import parse_json, read_text

    path = Path(path)
    data = parse_json(read_text(path, "ground-truth file", 256 << 20), path, "ground truth")
    return parse_groundtruth(data, path)


def find_groundtruth(dataset_dir: str | Path, explicit: str | Path | None = None) -> Path | None:
    """The ground-truth file of a dataset, or None when there is none.

    ``explicit`` (``--groundtruth FILE``) wins and must exist. Otherwise, in the dataset folder (the
    folder itself, or the folder of a scene file) and then in its parent: ``groundtruth.json``,
    then ``groundtruth_<dataset folder name>.json`` (e.g. ``mosd/groundtruth_learn.json`` for
    ``mosd/learn``), then the only ``groundtruth*.json``. Several candidates that none of these
    rules picks raise ``InputError`` asking for ``--groundtruth``.
    """
    if explicit is not None:
        explicit = Path(explicit)
        if not explicit.is_file():
            raise InputError("ground-truth file not found", explicit)
        return explicit
    base = Path(dataset_dir)
    folder = base if base.is_dir() else base.parent
    for where in (folder, folder.parent):
        if not where.is_dir():
            continue
        for name in (GROUNDTRUTH_NAME, f"groundtruth_{folder.name}.json"):
            if (where / name).is_file():
                return where / name
        found = sorted(p for p in where.glob("groundtruth*.json") if p.is_file())
        if len(found) == 1:
            return found[0]
        if len(found) > 1:
            raise InputError(f"several ground-truth files ({', '.join(p.name for p in found)}); "
                             "choose one with --groundtruth FILE", where)
    return None


# ---------------------------------------------------------------------------------------------------
# Locating annotations in a frame


def _bbox_of_mask(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    from kinrec.io.masks import mask_bbox

    return mask_bbox(mask)


def gt_objects(frame: Frame, scene_gt: SceneGroundTruth, *, include_unknown: bool = True,
               object_masks: Callable[[Frame], list[np.ndarray]] | None = None) -> list[GTObject]:
    """Locate a scene's annotated objects in its frame.

    Args:
        frame: the scene as loaded (organised or not); needs ``frame.labels`` when any object of the
            scene has ``mask_labels``.
        scene_gt: the scene's annotations.
        include_unknown: also return the objects listed under ``unknown`` (after ``objects``).
        object_masks: a table-top segmentation, frame -> (H, W) bool masks of the objects found (a
            later stage's, e.g. ``kinrec.segment``), to give objects annotated by a ``bbox`` only
            their points; None leaves them located by the box alone (``indices`` None).

    Returns:
        One ``GTObject`` per annotation, file order. ``indices`` are the finite points whose label is
        in ``mask_labels``, or that the ``mask`` image covers, or (``bbox`` only, with ``object_masks``)
        of the segmented object with most pixels in the box, cut to it (so
        ``frame.select(obj.indices)`` is a NaN-free view of the object; it may be empty when the
        object has no valid point); ``mask`` their (H, W) pixel mask when the frame is organised;
        ``bbox`` and ``centroid`` from the annotation when given, else from the mask.

    Raises:
        InputError: an object has ``mask_labels`` but the frame has no label field.
    """
    annotated = scene_gt.all_objects if include_unknown else [(o, False) for o in scene_gt.objects]
    finite = frame.finite_mask if annotated else None
    segmented: list[np.ndarray] | None = None  # table-top objects' pixel masks, for box-only annotations
    out: list[GTObject] = []
    for ann, listed_unknown in annotated:
        indices = mask = None
        bbox = ann.bbox
        centroid = None if ann.centroid is None else np.asarray(ann.centroid, dtype=np.float64)
        if ann.mask_labels is not None:
            if frame.labels is None:
                raise InputError(f"ground truth gives mask_labels for {ann.name!r} but the scene has "
                                 "no label field", frame.source)
            point_mask = np.isin(frame.labels, np.asarray(ann.mask_labels, dtype=frame.labels.dtype))
            point_mask &= finite
            indices = np.flatnonzero(point_mask).astype(np.int64)
            if frame.shape is not None:
                mask = point_mask.reshape(frame.shape)
                if bbox is None:
                    bbox = _bbox_of_mask(mask)
            elif bbox is None and frame.pixels is not None and len(indices):
                uv = frame.pixels[indices]
                bbox = (int(uv[:, 0].min()), int(uv[:, 1].min()), int(uv[:, 0].max()), int(uv[:, 1].max()))
            if centroid is None and len(indices):
                centroid = frame.points[indices].astype(np.float64).mean(axis=0)
        elif ann.mask_file is not None:
            indices, mask, bbox, centroid = _from_mask_file(frame, ann, finite, bbox, centroid)
        elif ann.bbox is not None and frame.shape is not None and object_masks is not None:
            if segmented is None:
                segmented = object_masks(frame)
            indices, mask = _box_object(frame.shape, segmented, ann.bbox)
            if centroid is None and indices is not None:
                centroid = frame.points[indices].astype(np.float64).mean(axis=0)
        out.append(GTObject(
            name=ann.name, category=ann.category, color=ann.color, visibility=ann.visibility,
            support=ann.support, indices=indices, mask=mask, bbox=bbox, centroid=centroid,
            pose=ann.pose, listed_unknown=listed_unknown, annotation=ann))
    return out


def _box_object(shape: tuple[int, int], segmented: list[np.ndarray], bbox: tuple[float, ...]
                ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """An object given by its box only: the segmented object with the most pixels inside the box,
    cut to the box. Returns (indices (K,) int64, (H, W) bool mask), or (None, None) when no segmented
    object lies in the box (the object is then located by its box alone)."""
    h, w = shape
    u0, v0 = max(0, int(np.floor(bbox[0]))), max(0, int(np.floor(bbox[1])))
    u1, v1 = min(w - 1, int(np.ceil(bbox[2]))), min(h - 1, int(np.ceil(bbox[3])))
    box = np.zeros(shape, dtype=bool)
    box[v0:v1 + 1, u0:u1 + 1] = True
    inside = [(int((m & box).sum()), k) for k, m in enumerate(segmented)]
    best = max(inside, default=(0, -1))
    if best[0] == 0:
        return None, None
    mask = segmented[best[1]] & box
    return np.flatnonzero(mask).astype(np.int64), mask


def _from_mask_file(frame: Frame, ann: ObjectAnnotation, finite: np.ndarray, bbox: Any, centroid: Any
                    ) -> tuple[np.ndarray, np.ndarray, Any, Any]:
    """Indices, pixel mask, bbox and centroid of an object given as a mask PNG (``kinrec.io.masks``)."""
    from kinrec.io.masks import read_mask_image

    if frame.shape is None:
        raise InputError(f"ground truth gives a mask image for {ann.name!r} but the scene is not an image "
                         "(organised) frame", frame.source)
    pixels = read_mask_image(ann.mask_file, frame.shape).reshape(-1) & finite
    indices = np.flatnonzero(pixels).astype(np.int64)
    mask = pixels.reshape(frame.shape)
    if bbox is None:
        bbox = _bbox_of_mask(mask)
    if centroid is None and len(indices):
        centroid = frame.points[indices].astype(np.float64).mean(axis=0)
    return indices, mask, bbox, centroid
