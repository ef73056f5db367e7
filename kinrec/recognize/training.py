"""Training: turn a dataset into database rows (``ViewRecord``), in parallel, then append them.

Datasets (see ``collect_views``):
- a folder per object holding view PCDs or RGB-D pairs (``kinrec.io.datasets``), where a view that
  is a whole scene is reduced to the object nearest the camera on the table (RoboCup thesis trainer);
- the Washington RGB-D Object layout ``category/instance/...``;
- annotated scenes (a ground-truth file): each annotated object's mask is one view.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from kinrec.db.views import ModelViews, ViewRecord
from kinrec.errors import InputError
from kinrec.frame import Frame
from kinrec.recognize.config import DescribeConfig
from kinrec.recognize.description import describe_view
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


@dataclass
class TrainResult:
    records: list[ViewRecord]
    skipped: list[tuple[str, str]] = field(default_factory=list)  # (file, reason)


def object_of_job(job: ViewJob, frame: Frame) -> tuple[Frame, np.ndarray | None]:
    """The object's points of a job's frame and its table plane (or None)."""
    if job.mask_labels is not None:
        if frame.labels is None:
            raise InputError("ground truth names mask labels but the file has no label field", job.path)
        sel = np.isin(frame.labels, job.mask_labels) & frame.finite_mask
        if not sel.any():
            raise InputError(f"no points with labels {list(job.mask_labels)}", job.path)
        table = None
        if job.table_labels:
            from kinrec.segment.geometry import fit_plane

            tsel = np.isin(frame.labels, job.table_labels) & frame.finite_mask
            if tsel.sum() >= 3:
                table = fit_plane(frame.points[tsel].astype(np.float64))
        return frame.select(sel), table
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


def describe_job(job: ViewJob, config: DescribeConfig, use_file_normals: bool = False) -> ViewRecord:
    """Load and describe one view (runs in a worker process)."""
    from kinrec.io import load_frame

    frame = load_frame(job.path)
    obj, table = object_of_job(job, frame)
    return describe_view(obj, name=job.name, category=job.category, color=job.color,
                         source=str(job.path) + (f"#{list(job.mask_labels)}" if job.mask_labels else ""),
                         config=config, use_file_normals=use_file_normals, table=table,
                         meta=dict(job.meta))


def _describe_safe(args: tuple[ViewJob, DescribeConfig, bool]) -> ViewRecord | tuple[str, str]:
    job, cfg, file_normals = args
    try:
        return describe_job(job, cfg, file_normals)
    except InputError as exc:
        return (str(job.path), exc.message)


def describe_jobs(jobs: list[ViewJob], config: DescribeConfig | None = None, *, n_jobs: int = 1,
                  use_file_normals: bool = False,
                  progress: Callable[[int], None] | None = None) -> TrainResult:
    """Describe every job (in ``n_jobs`` processes); unreadable views are skipped with their reason."""
    cfg = config or DescribeConfig()
    out = TrainResult(records=[])
    args = [(j, cfg, use_file_normals) for j in jobs]
    if n_jobs <= 1 or len(jobs) < 8:
        results: Iterable = map(_describe_safe, args)
        for r in results:
            _collect(out, r, progress)
    else:
        with ProcessPoolExecutor(max_workers=n_jobs, initializer=die_with_parent) as pool:
            for r in pool.map(_describe_safe, args, chunksize=4):
                _collect(out, r, progress)
    return out


def _collect(out: TrainResult, r: ViewRecord | tuple[str, str], progress: Callable[[int], None] | None) -> None:
    if isinstance(r, ViewRecord):
        out.records.append(r)
    else:
        out.skipped.append(r)
    if progress:
        progress(1)


def jobs_from_groundtruth(gt_path: Path, scene_dir: Path, scenes: Iterable[str] | None = None) -> list[ViewJob]:
    """One job per annotated object of each scene (optionally only ``scenes``)."""
    from kinrec.evaluate.groundtruth import load_groundtruth
    from kinrec.io import find_scenes

    gt = load_groundtruth(gt_path)
    files = {p.stem: p for p in find_scenes([scene_dir])}
    wanted = set(scenes) if scenes is not None else None
    jobs = []
    for stem, sgt in gt.scenes.items():
        if wanted is not None and stem not in wanted:
            continue
        if stem not in files:
            raise InputError(f"ground truth names scene {stem!r}, which is not in {scene_dir}", gt_path)
        for obj in sgt.objects:
            if obj.mask_labels is None:
                continue
            jobs.append(ViewJob(name=obj.name, category=obj.category or obj.name, color=obj.color,
                                path=files[stem], mask_labels=tuple(obj.mask_labels),
                                table_labels=sgt.table_labels,
                                meta=(("scene", stem), ("visibility", obj.visibility))))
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


def build_models(records: list[ViewRecord], calibrate_thresholds: bool = True) -> ModelViews:
    """In-memory ``ModelViews`` with calibration stats (used by evaluation folds)."""
    from kinrec.recognize.calibration import calibrate

    models = ModelViews.from_records(records)
    if calibrate_thresholds:
        models.stats = calibrate(models)
    return models
