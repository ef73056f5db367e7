"""Describe one object's points: every registered descriptor, computed once.

The same function describes training views (stored as ``ViewRecord``) and scene objects (queries),
so database and queries can never disagree on normals, binning or voxel size.

Descriptors are pluggable: ``register_descriptor(key, fn)`` maps a database key to a function of one
object's ``DescriptorInput`` (points, normals, colours and, for image descriptors, the frame and the
object's pixel mask). Training computes every registered key for each view; the descriptor math
itself lives as pure functions in ``kinrec.features``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from datetime import UTC, datetime

import numpy as np
from scipy.spatial import cKDTree

from kinrec.db.views import ViewRecord
from kinrec.errors import InputError
from kinrec.features import crh, estimate_normals, fpfh_hue, hs_histogram, vfh
from kinrec.frame import Frame
from kinrec.recognize.config import DescribeConfig
from kinrec.segment.geometry import oriented_size
from kinrec.segment.types import SceneObject


@dataclass
class ObjectDescription:
    """All descriptors of one object view.

    points (N, 3) float32 and normals (N, 3) float32 with NaN normals removed; colors (N, 3) uint8
    or None; cloud/cloud_normals: (M, 3) the 5 mm voxelised view; tree: kd-tree of ``cloud``.
    """

    points: np.ndarray
    normals: np.ndarray
    colors: np.ndarray | None
    centroid: np.ndarray
    size: np.ndarray
    descriptors: dict[str, np.ndarray]
    cloud: np.ndarray
    cloud_normals: np.ndarray
    tree: cKDTree
    on_table: bool = False  # size measured above a known table (else above the lowest point)
    object: SceneObject | None = None  # the segmented object (indices, mask, bbox into the frame)


@dataclass(frozen=True)
class DescriptorInput:
    """What a descriptor function sees of one object.

    points (N, 3) float32 and normals (N, 3) float32 (unit, NaN-free) at the described resolution;
    colors: (M, 3) uint8 of every point of the object (M >= N: colour histograms use every pixel),
    or None; frame: the whole frame and mask: (H, W) bool the object's pixels, when known (scene
    objects of organised frames; None for training views given as clouds); computed: the
    descriptors already computed for this object, in registration order (e.g. ``fpfh_hue`` reuses
    ``vfh``); shared: intermediate results several descriptors of this object derive from the same
    input (e.g. its image form, ``image_object.described_image``), made once.
    """

    points: np.ndarray
    normals: np.ndarray
    colors: np.ndarray | None
    config: DescribeConfig
    frame: Frame | None = None
    mask: np.ndarray | None = None
    computed: dict[str, np.ndarray] = field(default_factory=dict)
    shared: dict[str, object] = field(default_factory=dict)


DescriptorFunction = Callable[[DescriptorInput], np.ndarray]
_DESCRIPTORS: dict[str, DescriptorFunction] = {}
_NEEDS: dict[str, tuple[str, ...]] = {}


def register_descriptor(key: str, function: DescriptorFunction, *, needs: tuple[str, ...] = ()) -> None:
    """Compute ``function`` for every described object and store it as database key ``key``.

    ``needs``: keys (registered earlier) that ``function`` reads from ``DescriptorInput.computed``, so
    that a query asking only for ``key`` computes them too.
    """
    _DESCRIPTORS[key] = function
    _NEEDS[key] = tuple(needs)


def unregister_descriptor(key: str) -> None:
    _DESCRIPTORS.pop(key, None)
    _NEEDS.pop(key, None)


def _with_needs(keys: Iterable[str]) -> set[str]:
    """``keys`` and, transitively, the keys their functions read."""
    wanted: set[str] = set()
    todo = list(keys)
    while todo:
        key = todo.pop()
        if key not in wanted:
            wanted.add(key)
            todo.extend(_NEEDS.get(key, ()))
    return wanted


def descriptor_keys() -> tuple[str, ...]:
    """The registered database descriptor keys, in computation order."""
    return tuple(_DESCRIPTORS)


def _vfh(d: DescriptorInput) -> np.ndarray:
    return vfh(d.points, d.normals, binning=d.config.binning)


def _vfh_pcl(d: DescriptorInput) -> np.ndarray:
    return d.computed["vfh"] if d.config.binning == "pcl" else vfh(d.points, d.normals, binning="pcl")


def _fpfh_hue(d: DescriptorInput) -> np.ndarray:
    h = d.computed["vfh"]
    if d.colors is None:
        return np.concatenate([h[:135], np.zeros(120, np.float32)])
    return fpfh_hue(h, d.colors, value_threshold=d.config.value_threshold)


def _hs_hist(d: DescriptorInput) -> np.ndarray:
    return np.zeros(30 * 32, np.float32) if d.colors is None else hs_histogram(d.colors).ravel()


register_descriptor("vfh", _vfh)
register_descriptor("crh", lambda d: crh(d.points, d.normals))
register_descriptor("vfh_pcl", _vfh_pcl, needs=("vfh",))
register_descriptor("fpfh_hue", _fpfh_hue, needs=("vfh",))
register_descriptor("hs_hist", _hs_hist)


def _column_min(a: np.ndarray) -> np.ndarray:
    """(C,) minimum of each column of an (N, C) array: the same values as ``a.min(axis=0)``, ten
    times faster for a few columns (one contiguous reduction per column instead of a strided one)."""
    return np.array([a[:, c].min() for c in range(a.shape[1])], dtype=a.dtype)


def _column_max(a: np.ndarray) -> np.ndarray:
    """(C,) maximum of each column of an (N, C) array (as ``_column_min``)."""
    return np.array([a[:, c].max() for c in range(a.shape[1])], dtype=a.dtype)


def _voxel_index(points: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """(N,) voxel number of each point and (M,) points per voxel, voxels in key order."""
    keys = np.floor(points / voxel).astype(np.int64)
    keys -= _column_min(keys)
    span = _column_max(keys) + 1
    flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]  # one int64 per voxel: fast unique
    _, inverse, counts = np.unique(flat, return_inverse=True, return_counts=True)
    return inverse.ravel(), counts


def _voxel_mean(values: np.ndarray, inverse: np.ndarray, counts: np.ndarray) -> np.ndarray:
    m = len(counts)
    return np.stack([np.bincount(inverse, values[:, i], m) for i in range(values.shape[1])], axis=1) / counts[:, None]


def voxel_grid(points: np.ndarray, voxel: float, *extra: np.ndarray) -> list[np.ndarray]:
    """Voxel-grid centroids (PCL ``VoxelGrid``) of (N, 3) points, and the per-voxel mean of each
    (N, C) array in ``extra`` (e.g. colours). Returns [(M, 3) float32 points, (M, C) means...]."""
    inverse, counts = _voxel_index(points, voxel)
    out = [_voxel_mean(points.astype(np.float64), inverse, counts).astype(np.float32)]
    out += [_voxel_mean(e.astype(np.float64), inverse, counts) for e in extra]
    return out


def voxel_downsample(points: np.ndarray, normals: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """Voxel-grid centroids of (N, 3) points with their mean normals renormalised (unit).

    Returns (M, 3) float32 points and (M, 3) float32 normals, in voxel-key order.
    """
    pts, nrm = voxel_grid(points, voxel, normals)
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    return pts, nrm.astype(np.float32)


def reduce_points(frame: Frame, max_points: int) -> tuple[Frame, float | None]:
    """``frame`` as it is, or - above ``max_points`` finite points - their voxel grid at the smallest leaf (1, 2, 4...
    mm) under the cap, with mean colours and renormalised mean normals: normals on a million points
    take minutes (memory stays bounded either way).

    Returns the frame and the leaf used (m), or None when it was kept as it is (``max_points`` <= 0:
    never reduce).
    """
    from dataclasses import replace

    if max_points <= 0 or int(frame.finite_mask.sum()) <= max_points:
        return frame, None
    frame = frame.dropna()
    leaf = 0.001
    extra = [a.astype(np.float64) for a in (frame.colors, frame.normals) if a is not None]
    while True:
        points, *means = voxel_grid(frame.points, leaf, *extra)
        if len(points) <= max_points:
            break
        leaf *= 2
    colors = np.rint(means.pop(0)).astype(np.uint8) if frame.colors is not None else None
    normals = None
    if frame.normals is not None:
        normals = means.pop(0)
        normals = (normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)).astype(np.float32)
    return replace(frame, points=points, colors=colors, normals=normals, labels=None, pixels=None,
                   shape=None), leaf


def describe_points(points: np.ndarray, colors: np.ndarray | None, *, normals: np.ndarray | None = None,
                    table: np.ndarray | None = None, config: DescribeConfig | None = None,
                    source: str = "", frame: Frame | None = None,
                    mask: np.ndarray | None = None, keys: Iterable[str] | None = None,
                    timings: dict[str, float] | None = None) -> ObjectDescription:
    """Describe an object given as (N, 3) float32 points (NaN-free) and optional (N, 3) uint8 colours.

    ``normals``: use these (N, 3) instead of estimating them (e.g. a PCD's own normals).
    ``table``: the supporting plane [a, b, c, d] (4,), for the oriented size; None: a level table
    under the lowest point (camera -y up), as for turntable training views.
    ``frame``, ``mask``: the whole frame and the object's (H, W) pixels, for image descriptors.
    ``keys``: compute only these descriptors (and those they need), e.g. a method's
    ``Method.descriptors`` for a query; None (training): every registered descriptor.
    ``timings``: when given, each computed descriptor's CPU seconds (``time.process_time``) are
    added to it under its key (the benches' per-descriptor breakdown).
    """
    cfg = config or DescribeConfig()
    points = np.ascontiguousarray(points, dtype=np.float32)
    if len(points) < 10:
        raise InputError(f"object has only {len(points)} points; at least 10 are needed to describe it",
                         source or None)
    full_colors = colors
    if normals is None:
        if cfg.describe_voxel > 0:
            # Even density whatever the distance, and normals in ms instead of a second (dense near
            # objects have thousands of neighbours within the normal radius).
            points = voxel_grid(points, cfg.describe_voxel)[0]
            colors = None
        normals = estimate_normals(points, radius=cfg.normal_radius)
    ok = np.isfinite(normals).all(axis=1)
    points, normals = points[ok], np.ascontiguousarray(normals[ok], dtype=np.float32)
    colors = None if colors is None else colors[ok]
    if full_colors is not None and colors is None:
        colors = full_colors  # colour histograms use every pixel's colour
    if len(points) < 10:
        raise InputError("object has fewer than 10 points with a valid normal", source or None)
    centroid = points.astype(np.float64).mean(axis=0)
    desc: dict[str, np.ndarray] = {}
    view = DescriptorInput(points=points, normals=normals, colors=colors, config=cfg, frame=frame,
                           mask=mask, computed=desc)
    wanted = None if keys is None else _with_needs(keys)
    for key, function in _DESCRIPTORS.items():
        if wanted is None or key in wanted:
            t0 = time.process_time()
            desc[key] = function(view)
            if timings is not None:
                timings[key] = timings.get(key, 0.0) + time.process_time() - t0
    cloud, cloud_normals = voxel_downsample(points, normals, cfg.voxel)
    colors = None if colors is None or len(colors) != len(points) else colors
    on_table = table is not None
    if table is None:
        table = np.array([0.0, -1.0, 0.0, float(points[:, 1].max())])
    size = oriented_size(points, np.asarray(table, dtype=np.float64))
    return ObjectDescription(points=points, normals=normals, colors=colors, centroid=centroid, size=size,
                             descriptors=desc, cloud=cloud, cloud_normals=cloud_normals,
                             tree=cKDTree(cloud), on_table=on_table)


def describe_view(frame: Frame, *, name: str, category: str = "", color: str = "", source: str = "",
                  config: DescribeConfig | None = None, use_file_normals: bool = False,
                  table: np.ndarray | None = None, meta: dict[str, str] | None = None,
                  keys: Iterable[str] | None = None) -> ViewRecord:
    """A database row for one training view: ``frame`` holds one object's points (NaNs are dropped).

    ``keys``: store only these descriptors (and those they need), e.g. the ``Method.descriptors``
    of the methods ``kinrec train --methods`` names; None: every registered descriptor."""
    frame = frame.dropna()
    src = source or str(frame.source or "")
    normals = frame.normals if use_file_normals else None
    d = describe_points(frame.points, frame.colors, normals=normals, table=table, config=config, source=src,
                        frame=frame, keys=keys)  # the view itself: image descriptors rasterise it
    return ViewRecord(
        name=name, category=category or name, color=color, descriptors=d.descriptors, cloud=d.cloud,
        cloud_normals=d.cloud_normals, centroid=d.centroid, size=d.size, n_points=len(d.points),
        source=src, time=datetime.now(UTC).isoformat(timespec="seconds"), meta=dict(meta or {}),
    )


VIEW_DESCRIPTORS = ("vfh", "vfh-pcl", "crh", "fpfh-hue", "hs-hist")
"""Descriptors of ``describe_whole_view`` (``kinrec describe --descriptor``)."""
NORMAL_SOURCES = ("auto", "file", "estimate")


@dataclass
class ViewDescriptor:
    """One descriptor of a whole view: values (D,) float32, the points used, where normals came from
    (``file``, ``r=<radius>``, or None when the descriptor needs none)."""

    descriptor: str
    values: np.ndarray
    n_points: int
    normals: str | None


def describe_whole_view(frame: Frame, descriptor: str, normals: str = "auto", radius: float = 0.015
                        ) -> ViewDescriptor:
    """A descriptor of a whole view, as PCL's ``pcl_vfh_estimation`` computes it: NaN points dropped,
    normals from the file (``normals="file"``, or ``auto`` when it has them) or estimated at
    ``radius`` (PCL ``NormalEstimation``), points whose normal is not finite dropped before the
    descriptor. ``descriptor``: one of ``VIEW_DESCRIPTORS``. InputError (naming the frame's file)
    when the view lacks what the descriptor needs."""
    if descriptor not in VIEW_DESCRIPTORS:
        raise ValueError(f"descriptor must be one of {', '.join(VIEW_DESCRIPTORS)}, not {descriptor!r}")
    if normals not in NORMAL_SOURCES:
        raise ValueError(f"normals must be one of {', '.join(NORMAL_SOURCES)}, not {normals!r}")
    path = frame.source
    frame = frame.dropna()
    points, colors = frame.points, frame.colors
    if normals == "file" and frame.normals is None:
        raise InputError("has no normal_x normal_y normal_z fields (use --normals estimate)", path)
    use_file = frame.normals is not None and normals in ("auto", "file")
    if descriptor in ("fpfh-hue", "hs-hist") and colors is None:
        raise InputError(f"has no colour (rgb/rgba field), needed for {descriptor}", path)
    if descriptor == "hs-hist":
        assert colors is not None
        return ViewDescriptor(descriptor, hs_histogram(colors).ravel(), len(points), None)
    if len(points) < 3:
        raise InputError(f"has {len(points)} finite points; a descriptor needs at least 3", path)
    n = (np.asarray(frame.normals, dtype=np.float32) if use_file
         else estimate_normals(points, radius=radius))
    ok = np.isfinite(n).all(axis=1)
    points, n = points[ok], n[ok]
    if len(points) < 3:
        raise InputError(f"only {len(points)} points have a finite normal (try a larger --radius)", path)
    if descriptor == "crh":
        values = crh(points, n)
    else:
        h = vfh(points, n, binning="pcl" if descriptor == "vfh-pcl" else "paper")
        values = fpfh_hue(h, colors[ok]) if descriptor == "fpfh-hue" and colors is not None else h
    return ViewDescriptor(descriptor, values, int(len(points)), "file" if use_file else f"r={radius:g}")
