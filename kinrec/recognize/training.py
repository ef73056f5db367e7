"""Training: turn a dataset into database rows (``ViewRecord``), in parallel, then append them.

Datasets (see ``collect_views``):
- a folder per object holding view PCDs or RGB-D pairs (``kinrec.io.datasets``), where a view that
  is a whole scene is reduced to the object nearest the camera on the table (RoboCup thesis trainer);
- the Washington RGB-D Object layout ``category/instance/...``;
- annotated scenes (a ground-truth file): each annotated object is one view - its ``mask_labels``
  (a PCD's ``label`` field or an RGB-D frame's instance-label PNG), its ``mask`` PNG, or for an object
  given by a ``bbox`` only, the table-top segmentation's object inside the box (``table_top_masks``).
  Scenes are keyed by their frame stem (``kinrec.io.naming.frame_stem``: ``000002`` for
  ``000002-color.png``).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from kinrec.allocator import retain_freed_memory
from kinrec.db.views import ModelViews, ViewRecord
from kinrec.errors import InputError
from kinrec.frame import Frame
from kinrec.io.groundtruth import (
    ObjectAnnotation,
    SceneGroundTruth,
    find_groundtruth,
    gt_objects,
    load_groundtruth,
)
from kinrec.recognize.calibration import names_and_descriptors
from kinrec.recognize.config import DescribeConfig
from kinrec.recognize.description import describe_view
from kinrec.recognize.parallel import open_executor
from kinrec.recognize.registry import TRAINED_METHODS, calibrate_all, method_descriptors
from kinrec.segment.geometry import fit_plane
from kinrec.segment.types import Segmentation
from kinrec.workers import die_with_parent


@dataclass(frozen=True)
class ViewJob:
    """One view to describe: a file (whole view or scene) or one annotated object of a scene."""

    name: str
    category: str
    color: str
    path: Path
    mask_labels: tuple[int, ...] | None = None  # annotated scene: the object's label values
    table_labels: tuple[int, ...] | None = None
    meta: tuple[tuple[str, str], ...] = ()
    annotation: ObjectAnnotation | None = None  # annotated scene: the object as the file gives it


@dataclass
class TrainResult:
    records: list[ViewRecord]
    skipped: list[tuple[str, str]] = field(default_factory=list)  # (file, reason)


def table_plane(frame: Frame, table_labels: Sequence[int] | None) -> np.ndarray | None:
    """(4,) float64 [a, b, c, d] least-squares plane of the frame's points whose ``label`` is one of
    ``table_labels`` (unit normal, d > 0: the camera above it), or None without table labels or
    with fewer than 3 such points."""
    if not table_labels or frame.labels is None:
        return None
    sel = np.isin(frame.labels, np.asarray(table_labels, dtype=frame.labels.dtype)) & frame.finite_mask
    if sel.sum() < 3:
        return None
    return fit_plane(frame.points[sel].astype(np.float64))


def table_top_masks(frame: Frame, method: str = "auto", config: object | None = None) -> list[np.ndarray]:
    """(H, W) bool pixel masks of the objects ``kinrec.segment.segment`` finds on the table(s) of an
    organised frame, largest first (none for an unorganised one): what ``gt_objects`` cuts a box-only
    annotation from (io cannot import segment, so recognize and evaluate pass this in)."""
    if frame.shape is None:
        return []
    from kinrec.segment import segment

    return _masks_of(segment(frame, method, config), frame.shape)  # type: ignore[arg-type]


def _masks_of(seg: Segmentation, shape: tuple[int, int]) -> list[np.ndarray]:
    labels = seg.label_image(shape)
    return [labels == obj.index + 1 for obj in seg.objects]


def _annotated_object(job: ViewJob, annotation: ObjectAnnotation, frame: Frame) -> tuple[Frame, np.ndarray | None]:
    """An annotated object's points (``gt_objects``: its mask labels, mask PNG or the segmented object
    in its box) and its table plane: the scene's ``table_labels``, else (organised frames) the plane
    of the table the table-top segmentation puts the object on, else None."""
    from kinrec.segment import segment

    segmented: list[Segmentation] = []

    def object_masks(f: Frame) -> list[np.ndarray]:
        segmented.append(segment(f))
        return _masks_of(segmented[0], f.shape)  # type: ignore[arg-type]

    scene = SceneGroundTruth(stem=job.path.stem, objects=[annotation])
    (located,) = gt_objects(frame, scene, object_masks=object_masks)
    if located.indices is None:
        raise InputError(f"no table-top object found inside the box {list(annotation.bbox or ())} of "
                         f"{annotation.name!r}", job.path)
    if len(located.indices) == 0:
        raise InputError(f"the mask of {annotation.name!r} covers no point with valid depth", job.path)
    plane = table_plane(frame, job.table_labels)
    if plane is None and frame.shape is not None:
        seg = segmented[0] if segmented else segment(frame)
        plane = _table_under(seg, located.indices)
    return frame.select(located.indices), plane


def _table_under(seg: Segmentation, indices: np.ndarray) -> np.ndarray | None:
    """(4,) plane of the table holding the segmented object that shares most points with ``indices``,
    or None when no segmented object on a table overlaps them."""
    best = max(((len(np.intersect1d(o.indices, indices)), o) for o in seg.objects), key=lambda t: t[0],
               default=(0, None))
    obj = best[1]
    if best[0] == 0 or obj is None or obj.table is None or not seg.tables:
        return None
    return seg.tables[obj.table].coefficients


def object_of_job(job: ViewJob, frame: Frame) -> tuple[Frame, np.ndarray | None]:
    """The object's points of a job's frame and its table plane (or None)."""
    if job.annotation is not None:
        return _annotated_object(job, job.annotation, frame)
    if job.mask_labels is not None:
        if frame.labels is None:
            raise InputError("ground truth names mask labels but the file has no label field", job.path)
        sel = np.isin(frame.labels, job.mask_labels) & frame.finite_mask
        if not sel.any():
            raise InputError(f"no points with labels {list(job.mask_labels)}", job.path)
        return frame.select(sel), table_plane(frame, job.table_labels)
    if frame.is_organized:
        # A whole scene: keep the object nearest the camera on the table.
        from kinrec.segment import segment

        seg = segment(frame)
        if not seg.objects:
            raise InputError("no object found on a table in this scene view", job.path)
        obj = min(seg.objects, key=lambda o: float(np.linalg.norm(o.centroid)))
        table = seg.tables[obj.table].coefficients if obj.table is not None and seg.tables else None
        return frame.select(obj.indices), table
    return frame.dropna(), None


def describe_job(job: ViewJob, config: DescribeConfig, use_file_normals: bool = False,
                 keys: tuple[str, ...] | None = None) -> ViewRecord:
    """Load and describe one view (runs in a worker process); ``keys``: only these descriptors
    (``describe_view``)."""
    from kinrec.io import load_frame
    from kinrec.render.output import view_pose

    frame = load_frame(job.path)
    obj, table = object_of_job(job, frame)
    rec = describe_view(obj, name=job.name, category=job.category, color=job.color,
                        source=str(job.path) + _source_suffix(job),
                        config=config, use_file_normals=use_file_normals, table=table,
                        meta=dict(job.meta), keys=keys)
    # The object's pose in the view when it is known (a ground-truth pose, or a rendered view's
    # _pose.json), so that evaluate can report pose errors of what this view names.
    ann = job.annotation
    rec.pose = ann.pose if ann is not None and ann.pose is not None else view_pose(job.path)
    return rec


def _source_suffix(job: ViewJob) -> str:
    """Which part of a scene file a view is: ``#[labels]``, ``#mask=<file>`` or ``#bbox=[...]``."""
    ann = job.annotation
    if job.mask_labels:
        return f"#{list(job.mask_labels)}"
    if ann is not None and ann.mask_file is not None:
        return f"#mask={ann.mask_file.name}"
    if ann is not None and ann.bbox is not None:
        return f"#bbox={[round(b, 1) for b in ann.bbox]}"
    return ""


def _describe_safe(args: tuple[ViewJob, DescribeConfig, bool, tuple[str, ...] | None]
                   ) -> ViewRecord | tuple[str, str]:
    job, cfg, file_normals, keys = args
    try:
        return describe_job(job, cfg, file_normals, keys)
    except InputError as exc:
        return (str(job.path), exc.message)


def _local_worker() -> None:
    """A ``--jobs`` worker: dies with its parent (a killed ``train`` leaves none behind)."""
    die_with_parent()
    retain_freed_memory()


def _cluster_worker() -> None:
    """A Dask worker (its own process, not forked from here): the allocator setting only."""
    retain_freed_memory()


def describe_jobs(jobs: list[ViewJob], config: DescribeConfig | None = None, *, n_jobs: int = 1,
                  use_file_normals: bool = False,
                  progress: Callable[[int], None] | None = None,
                  scheduler: str | None = None, keys: Iterable[str] | None = None,
                  sink: Callable[[ViewRecord], None] | None = None) -> TrainResult:
    """Describe every job (in ``n_jobs`` processes, or on the Dask cluster at ``scheduler``; see
    ``kinrec.recognize.parallel``); unreadable views are skipped with their reason. Records come
    back in job order wherever they were made, so every way gives the same database.

    ``keys``: store only these descriptor keys (``method_descriptors`` of the methods trained
    for); None: every registered descriptor. ``sink``: each record is handed to it as it comes
    (in job order; e.g. ``StagedViews.add``) instead of being kept in ``TrainResult.records``."""
    cfg = config or DescribeConfig()
    out = TrainResult(records=[])
    wanted = None if keys is None else tuple(keys)
    retain_freed_memory()  # per-view arrays reuse freed memory (kinrec.allocator); forked workers inherit it
    args = [(j, cfg, use_file_normals, wanted) for j in jobs]
    local = 1 if len(jobs) < 8 else n_jobs
    # a killed `train --jobs` leaves no local workers behind (a cluster's workers are its own)
    with open_executor(local, scheduler, initializer=_cluster_worker if scheduler else _local_worker) as (executor, _):
        for r in executor.map(_describe_safe, args, chunksize=4):
            _collect(out, r, progress, sink)
    return out


def _collect(out: TrainResult, r: ViewRecord | tuple[str, str], progress: Callable[[int], None] | None,
             sink: Callable[[ViewRecord], None] | None = None) -> None:
    if isinstance(r, ViewRecord):
        (out.records.append if sink is None else sink)(r)
    else:
        out.skipped.append(r)
    if progress:
        progress(1)


def jobs_from_groundtruth(gt_path: Path, scene_dir: Path, scenes: Iterable[str] | None = None) -> list[ViewJob]:
    """One job per usable annotated object of each scene (optionally only ``scenes``): an object
    with ``mask_labels``, a ``mask`` PNG or a ``bbox`` (the table-top object inside it). Scenes are
    found by frame stem (``000002`` is ``000002-color.png``) or file stem.

    Raises ``InputError`` for a scene the folder does not hold, and naming the ground-truth file when
    it annotates objects but none of them has a mask or a box to train from."""
    from kinrec.io import find_scenes
    from kinrec.io.naming import frame_stem

    gt = load_groundtruth(gt_path)
    files: dict[str, Path] = {}
    for p in find_scenes([scene_dir]):
        files.setdefault(frame_stem(p), p)
        files.setdefault(p.stem, p)
    wanted = set(scenes) if scenes is not None else None
    jobs = []
    n_objects = 0
    for stem, sgt in gt.scenes.items():
        if wanted is not None and stem not in wanted:
            continue
        if stem not in files:
            raise InputError(f"ground truth names scene {stem!r}, which is not in {scene_dir}", gt_path)
        for obj in sgt.objects:
            n_objects += 1
            if obj.mask_labels is None and obj.mask_file is None and obj.bbox is None:
                continue
            jobs.append(ViewJob(name=obj.name, category=obj.category or obj.name, color=obj.color,
                                path=files[stem], mask_labels=obj.mask_labels,
                                table_labels=sgt.table_labels,
                                meta=(("scene", stem), ("visibility", obj.visibility)), annotation=obj))
    if n_objects and not jobs:
        raise InputError(f"none of the {n_objects} annotated objects has mask_labels, a mask or a bbox "
                         "to train from", gt_path)
    return jobs


def jobs_from_folders(dataset: Path) -> tuple[list[ViewJob], list[tuple[str, str]]]:
    """Jobs for a folder-per-object or Washington dataset, and the files skipped (with reasons)."""
    from kinrec.io.datasets import iter_view_sources

    sources = iter_view_sources(dataset)
    jobs = [ViewJob(name=s.name, category=s.category or s.name, color=s.color or "", path=Path(s.path),
                    meta=tuple(sorted((str(k), str(v)) for k, v in s.meta.items())))
            for s in sources]
    return jobs, [(str(sk.path), sk.reason) for sk in sources.skipped]


def default_jobs() -> int:
    return max(1, min(os.cpu_count() or 1, 4))


def calibration_stats(models: ModelViews, describe: DescribeConfig | None = None,
                      methods: Iterable[str] | None = None) -> dict:
    """The ``/stats`` of a model set: every registered method's ``Method.calibrate`` (or only those
    named in ``methods``) and the VFH binning its views were described with (queries must be
    described the same way)."""
    stats = calibrate_all(models, methods)
    stats["describe_binning"] = (describe or DescribeConfig()).binning
    return stats


def build_models(records: list[ViewRecord], calibrate_thresholds: bool = True,
                 describe: DescribeConfig | None = None, methods: Iterable[str] | None = None) -> ModelViews:
    """In-memory ``ModelViews`` with the same calibration as ``train_database`` gives a database
    (used by evaluation folds; ``methods``: calibrate only these, e.g. the one a fold scores)."""
    models = ModelViews.from_records(records)
    if calibrate_thresholds:
        models.stats = calibration_stats(models, describe, methods)
    return models


def find_view_jobs(dataset: Path, groundtruth: Path | None = None) -> tuple[list[ViewJob], list[tuple[str, str]]]:
    """The views of a training dataset: annotated scenes when a ground-truth file is given or found
    in ``dataset`` (``groundtruth*.json``), else a folder per object or the Washington layout.
    Returns the jobs and the files skipped (with reasons); InputError when there is no view."""
    if not dataset.exists():
        raise InputError("dataset not found", dataset)
    gt = groundtruth
    if gt is None and dataset.is_dir():
        gt = find_groundtruth(dataset)
    jobs, skipped = (jobs_from_groundtruth(gt, dataset), []) if gt is not None else jobs_from_folders(dataset)
    if not jobs and gt is not None:
        raise InputError("the ground-truth file annotates no object to train from", gt)
    if not jobs:
        raise InputError("no training views found (expected a folder per object, the Washington layout, "
                         "or a groundtruth.json)", dataset)
    return jobs, skipped


@dataclass
class TrainSummary:
    """What ``train_database`` did."""

    db: Path
    views_added: int
    views_total: int
    objects: int
    skipped: list[tuple[str, str]]  # (file, reason)
    seconds: float
    describe_seconds: float
    stats: dict
    replaced: int = 0  # views of the database an overwrite replaced (-1: it was damaged)
    methods: tuple[str, ...] | None = None  # the methods described and calibrated for (None: every one)


def train_database(dataset: Path, db: Path, *, describe: DescribeConfig | None = None, append: bool = False,
                   groundtruth: Path | None = None, n_jobs: int = 0, use_file_normals: bool = False,
                   progress: Callable[[int], None] | None = None,
                   on_jobs: Callable[[int], None] | None = None, scheduler: str | None = None,
                   overwrite: bool = False, methods: Iterable[str] | None = None,
                   method_configs: Mapping[str, Any] | None = None, stream: bool = True) -> TrainSummary:
    """Describe every view of ``dataset`` (``find_view_jobs``), calibrate every registered method on
    the whole model set (old + new views with ``append``) and write views and thresholds to ``db``
    in one atomic step.

    methods: train for these ``--method`` names only (``registry.parse_methods``): store only the
    descriptor keys they need (``Method.descriptors``), run only their calibrations (the ``fused``
    combiner is fitted only when ``fused`` is among them) and record them under the ``/stats`` key
    ``trained_methods``, so that recognising with another method says what to re-train with. None:
    every registered method. With ``append``, the methods the database was trained for are kept
    (its new views get the same keys as the old ones). ``method_configs``: name -> config instance
    of methods whose options read more keys (``Method.needs``: color-hist's ``keypoints = "orb"``).

    n_jobs: worker processes (0: one per core, at most 4); progress(k): k more views described;
    on_jobs(n): called once with the number of views found, before describing; scheduler: describe
    on that Dask cluster instead (``tcp://HOST:8786``), the records merged here into one append.
    An existing database is extended with ``append``, replaced with ``overwrite`` (not one of a newer
    schema), else refused (``DatabaseError``) - checked before describing and again under the lock.

    stream: write the views as they are described, in batches, to a staging file beside ``db``
    (``kinrec.db.store.StagedViews``), so that memory does not grow with the dataset (the clouds
    and descriptors are not kept; calibration reads the descriptors back); it becomes the database
    (or a shard of it) in one atomic rename, as the views of the in-memory path (False: every record
    in memory, then ``ModelDB.write_views``) would. A killed ``train`` leaves the old database or
    none, and a staging file the next writer removes.
    """
    from kinrec.db import ModelDB
    from kinrec.db.store import StagedViews
    from kinrec.errors import DatabaseError

    cfg = describe or DescribeConfig()
    mode = "append" if append else "overwrite" if overwrite else "new"
    if mode == "new" and db.exists() and not db.is_dir() and db.stat().st_size > 0:
        raise DatabaseError("already exists (use --append to add to it, or --overwrite to replace it)", db)
    names, keys = _methods_to_train(db, methods, append, method_configs)
    t0 = time.perf_counter()
    view_jobs, skipped = find_view_jobs(dataset, groundtruth)
    if on_jobs is not None:
        on_jobs(len(view_jobs))

    def stats(stored: ModelViews) -> dict:
        out = calibration_stats(_calibration_views(stored), cfg, names)
        if names is not None:
            out[TRAINED_METHODS] = list(names)
        return out

    def describe_all(sink: Callable[[ViewRecord], None] | None) -> TrainResult:
        return describe_jobs(view_jobs, cfg, n_jobs=n_jobs or default_jobs(), use_file_normals=use_file_normals,
                             progress=progress, scheduler=scheduler, keys=keys, sink=sink)

    def nothing_described(result: TrainResult) -> InputError:
        problems = skipped + result.skipped
        return InputError(f"none of the {len(view_jobs)} views could be described "
                          f"(first problem: {problems[0][1] if problems else 'unknown'})", dataset)

    # Create-or-append, calibration and write under one lock: calibrated on exactly what is stored.
    if stream:
        with StagedViews(db) as staged:
            result = describe_all(staged.add)
            if not staged.n_views:
                raise nothing_described(result)
            t_describe = time.perf_counter() - t0
            n_added = staged.n_views
            written = ModelDB.write_staged(staged, mode=mode, stats=stats)
    else:
        result = describe_all(None)
        if not result.records:
            raise nothing_described(result)
        t_describe = time.perf_counter() - t0
        n_added = len(result.records)
        written = ModelDB.write_views(db, result.records, mode=mode, stats=stats)
    return TrainSummary(db=db, views_added=n_added, views_total=written.n_views,
                        objects=len(written.db.list_objects()), skipped=skipped + result.skipped,
                        seconds=time.perf_counter() - t0, describe_seconds=t_describe, stats=written.stats,
                        replaced=written.replaced, methods=names)


def _methods_to_train(db: Path, methods: Iterable[str] | None, append: bool,
                      method_configs: Mapping[str, Any] | None = None
                      ) -> tuple[tuple[str, ...] | None, tuple[str, ...] | None]:
    """The methods a training run describes and calibrates for, and the descriptor keys it stores
    (None, None: every one): ``methods`` and the keys they read under ``method_configs``
    (``Method.needs``). With ``append`` they are joined by the methods the existing database was
    trained for (every one when it records none: it was trained before ``--methods``) and by every
    key its views have, so that the new views have the keys of the old ones (a config option, such
    as color-hist's keypoints, may have added some). The database is read once."""
    from kinrec.db import ModelDB
    from kinrec.recognize.description import descriptor_keys
    from kinrec.recognize.registry import get_method, method_names

    if methods is None:
        return None, None
    names = list(dict.fromkeys(methods))
    for n in names:
        get_method(n)  # InputError for an unknown name
    stored_keys: dict[str, int] = {}
    if append and db.exists() and not db.is_dir() and db.stat().st_size > 0:
        stored = ModelDB(db)
        before = stored.stats.get(TRAINED_METHODS)
        if not isinstance(before, list):
            return None, None
        names += [str(n) for n in before]
        stored_keys = stored.info()["descriptors"]
    chosen = tuple(n for n in method_names() if n in names)  # a method no longer registered drops out
    keys = method_descriptors(chosen, method_configs) or ()
    return chosen, tuple(dict.fromkeys((*keys, *(k for k in descriptor_keys() if k in stored_keys))))


def _calibration_views(stored: ModelViews) -> ModelViews:
    """The stored views as calibration reads them: the descriptor keys every view has (a key added
    after some views were trained is NaN for them and is left out, as before), names and descriptors."""
    descs = stored.descriptors
    # a database's descriptors are read when a calibration asks for them (DescriptorsOnDemand): the
    # check reads each key in blocks, not whole
    complete = getattr(descs, "complete", lambda k: not np.isnan(descs[k]).all(axis=1).any())
    keys = [k for k in descs if complete(k)]
    if len(keys) == len(descs):
        return stored
    return names_and_descriptors({k: descs[k] for k in keys}, np.asarray(stored.names))
