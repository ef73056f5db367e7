"""Run an evaluation: load the dataset, train per fold (or use a database), recognise every test
frame and score it. The result (``EvaluationRun``) holds per-detection and per-object records;
``kinrec.evaluate.report`` turns them into figures."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from kinrec.errors import InputError
from kinrec.evaluate.groundtruth import GTObject, ObjectAnnotation, gt_objects, load_groundtruth, table_plane
from kinrec.evaluate.matching import MatchCriteria
from kinrec.evaluate.scoring import DetectionRecord, TruthRecord, score_frame
from kinrec.evaluate.splits import (
    Split,
    is_view_dataset,
    open_scene_dataset,
    open_view_dataset,
    scene_folds,
    view_folds,
)
from kinrec.frame import Frame
from kinrec.workers import die_with_parent

MIN_VIEW_POINTS = 10  # describe_points' own minimum: fewer cannot be described

Progress = Callable[[str, int, int], None]  # (stage, done, total)


@dataclass
class EvalOptions:
    """What ``evaluate_dataset`` runs (the CLI's options)."""

    method: str = "vfh"
    split: Split | None = None
    unknown: frozenset[str] = frozenset()
    gt_masks: bool = False
    vote: int | None = None
    groundtruth: Path | None = None
    criteria: MatchCriteria = MatchCriteria()
    config: Any = None  # the pipeline's config dataclass (None: its defaults)
    describe: Any = None  # kinrec.recognize.config.DescribeConfig for training views and queries
    segment_method: str = "auto"
    segment_config: Any = None
    use_file_normals: bool = False
    n_jobs: int = 1  # worker processes for the test stage of scene folds (1: in this process)


@dataclass
class EvaluationRun:
    """Everything an evaluation produced (see ``kinrec.evaluate.report.summarize``)."""

    kind: str  # "scenes" or "views"
    dataset: Path
    method: str
    split: str | None
    groundtruth: Path | None
    detections: list[DetectionRecord] = field(default_factory=list)
    truths: list[TruthRecord] = field(default_factory=list)
    frame_ms: list[dict[str, float]] = field(default_factory=list)
    train_ms: list[float] = field(default_factory=list)
    n_folds: int = 0
    n_frames: int = 0
    n_train_views: list[int] = field(default_factory=list)
    model_names: list[str] = field(default_factory=list)
    unknown: list[str] = field(default_factory=list)
    gt_masks: bool = False
    vote: int | None = None
    notes: list[str] = field(default_factory=list)
    wall_s: float = 0.0


def load_frame(path: Path) -> Frame:
    """A scene or view file as a ``Frame``."""
    from kinrec.io import load_frame as io_load

    return io_load(path)


def _build_models(records: list) -> Any:
    from kinrec.recognize.training import build_models

    return build_models(records)


def _recognizer(models: Any, options: EvalOptions) -> Any:
    from kinrec.recognize import make_recognizer

    kwargs: dict[str, Any] = {"segment_method": options.segment_method}
    if options.describe is not None:
        kwargs["describe"] = options.describe
    if options.segment_config is not None:
        kwargs["segment_config"] = options.segment_config
    return make_recognizer(options.method, models, options.config, **kwargs)


def _describe(frame: Frame, *, name: str, category: str, color: str, source: str,
              table: np.ndarray | None, options: EvalOptions) -> Any:
    from kinrec.recognize import describe_view

    kwargs: dict[str, Any] = {}
    if options.describe is not None:
        kwargs["config"] = options.describe
    if table is not None:
        kwargs["table"] = table
    if options.use_file_normals:
        kwargs["use_file_normals"] = True
    return describe_view(frame, name=name, category=category, color=color, source=source, **kwargs)


def gt_segmentation(frame: Frame, truths: list[GTObject], plane: np.ndarray | None) -> Any:
    """A ``Segmentation`` whose objects are the ground-truth masks (``--gt-masks``), object i =
    truths[i] (objects without points are left out); the table from ``table_labels`` when known."""
    from kinrec.segment.geometry import oriented_size
    from kinrec.segment.types import SceneObject, Segmentation, TablePlane

    tables = [] if plane is None else [TablePlane(coefficients=plane, hull=np.zeros((0, 3), np.float32),
                                                  n_inliers=0)]
    objects = []
    for i, gt in enumerate(truths):
        if gt.indices is None or len(gt.indices) < MIN_VIEW_POINTS:
            continue
        pts = frame.points[gt.indices]
        size = (oriented_size(pts, plane) if plane is not None
                else (pts.max(0) - pts.min(0)).astype(np.float64))
        objects.append(SceneObject(
            index=i, indices=gt.indices, points=pts,
            colors=None if frame.colors is None else frame.colors[gt.indices],
            centroid=pts.astype(np.float64).mean(axis=0), size=size, table=0 if tables else None,
            mask=gt.mask, bbox=None if gt.bbox is None else tuple(int(b) for b in gt.bbox)))
    return Segmentation(tables=tables, objects=objects, method="groundtruth")


def _voter(n: int | None) -> Any:
    if not n or n <= 1:
        return None
    from kinrec.recognize.voting import MultiFrameVote

    return MultiFrameVote(window=n)


def _apply_vote(voter: Any, detections: list, points: np.ndarray) -> list:
    """The frame's detections renamed by the multi-frame vote (``kinrec.recognize.voting``): objects
    are tracked across consecutive frames by centroid, each named by its majority over the window."""
    from dataclasses import replace

    from kinrec.recognize.detection import UNKNOWN

    obs = []
    for d in detections:
        c = d.centroid
        if c is None and d.indices is not None and len(d.indices):
            c = points[d.indices].astype(np.float64).mean(axis=0)
        obs.append((np.zeros(3) if c is None else c, None if d.name == UNKNOWN else d.name, d.confidence))
    voted = voter.update(obs)
    return [replace(d, name=v.name or UNKNOWN, confidence=v.confidence) for d, v in zip(detections, voted)]


def evaluate_dataset(dataset: str | Path, *, models: Any = None, options: EvalOptions | None = None,
                     progress: Progress | None = None) -> EvaluationRun:
    """Evaluate recognition on a dataset (see ``kinrec.evaluate.splits`` for kinds and splits).

    models: a ``ModelViews`` (e.g. ``ModelDB(path).load()``) to score on every frame; required
        when ``options.split`` is None, ignored otherwise (each fold builds its own in memory).
    """
    options = options or EvalOptions()
    root = Path(dataset)
    if not root.exists():
        raise InputError("dataset not found", root)
    if options.split is None and models is None:
        raise InputError("give a model database (--db) or a --split to train per fold", root)
    t0 = time.perf_counter()
    if is_view_dataset(root):
        run = _evaluate_views(root, models, options, progress)
    else:
        run = _evaluate_scenes(root, models, options, progress)
    run.wall_s = time.perf_counter() - t0
    return run


# ---------------------------------------------------------------------------------------------------
# Scene datasets


@dataclass
class _Scene:
    stem: str
    path: Path
    frame: Frame
    truths: list[GTObject]
    plane: np.ndarray | None
    load_ms: float


def _evaluate_scenes(root: Path, models: Any, options: EvalOptions, progress: Progress | None
                     ) -> EvaluationRun:
    ds = open_scene_dataset(root, options.groundtruth)
    if ds.groundtruth is None:
        folder = root if root.is_dir() else root.parent
        raise InputError(f"no ground truth found (looked for groundtruth*.json in {folder} and "
                         f"{folder.parent}); pass --groundtruth FILE", root)
    if options.split is not None:
        scene_folds(["check"], options.split)  # a view-dataset split fails here, before loading
    gt = load_groundtruth(ds.groundtruth)
    names = {o.name for sc in gt.scenes.values() for o, _ in sc.all_objects}
    names |= set() if models is None else {str(n) for n in models.names}
    unknown_names = sorted(set(options.unknown) - names)
    if unknown_names:
        raise InputError(f"--unknown names objects not in the ground truth: {', '.join(unknown_names)}",
                         ds.groundtruth)
    run = EvaluationRun(kind="scenes", dataset=root, method=options.method,
                        split=None if options.split is None else str(options.split),
                        groundtruth=ds.groundtruth, gt_masks=options.gt_masks, vote=options.vote,
                        unknown=sorted(options.unknown))
    scene_paths = [p for p in ds.scenes if gt.scene(p.stem) is not None]
    missing = [p.stem for p in ds.scenes if gt.scene(p.stem) is None]
    if missing:
        run.notes.append(f"{len(missing)} scene(s) without ground truth not scored: "
                         f"{', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}")
    if not scene_paths:
        raise InputError(f"none of the {len(ds.scenes)} scenes is in the ground truth "
                         f"(keys are scene file stems, e.g. {ds.scenes[0].stem!r})", ds.groundtruth)
    scenes: list[_Scene] = []
    for k, path in enumerate(scene_paths):
        t = time.perf_counter()
        frame = load_frame(path)
        load_ms = (time.perf_counter() - t) * 1e3
        sgt = gt.scene(path.stem)
        assert sgt is not None
        scenes.append(_Scene(path.stem, path, frame, gt_objects(frame, sgt), table_plane(frame, sgt),
                             load_ms))
        if progress:
            progress("load", k + 1, len(scene_paths))
    voter = _voter(options.vote)

    if options.split is None:
        known = set(str(n) for n in models.names) - set(options.unknown)
        if options.unknown:
            keep = np.array([n not in options.unknown for n in models.names])
            models = models.subset(keep)
        run.n_folds, run.model_names = 1, sorted(known)
        run.n_train_views = [len(models)]
        if options.n_jobs > 1 and len(scenes) > 1 and voter is None:
            # One recogniser per worker over the shared models; scenes in chunks, scored in order.
            size = max(1, -(-len(scenes) // (2 * options.n_jobs)))
            chunks = [list(range(i, min(i + size, len(scenes)))) for i in range(0, len(scenes), size)]
            pool = _open_pool(scenes, options, models)
            try:
                done = 0
                results_per_chunk = pool.map(_recognize_fold_worker, [(c, None) for c in chunks])
                for chunk, results in zip(chunks, results_per_chunk):
                    for si, result in zip(chunk, results):
                        _test_scene(run, None, scenes[si], known, "db", options, None, result=result)
                        done += 1
                        if progress:
                            progress("test", done, len(scenes))
            finally:
                pool.shutdown()
            return run
        recognizer = _recognizer(models, options)
        for k, sc in enumerate(scenes):
            _test_scene(run, recognizer, sc, known, "db", options, voter)
            if progress:
                progress("test", k + 1, len(scenes))
        return run

    # Training views: every annotated object's mask, described once and shared by the folds.
    pool = _open_pool(scenes, options) if options.n_jobs > 1 and len(scenes) > 1 else None
    try:
        view_records: list[tuple[int, Any]] = []
        per_scene = (pool.map(_describe_scene_worker, range(len(scenes))) if pool is not None
                     else (_describe_scene(sc.stem, sc.path, sc.frame, sc.truths, sc.plane, options)
                           for sc in scenes))
        for si, outcomes in enumerate(per_scene):
            for kind, value, ms in outcomes:
                if kind == "note":
                    run.notes.append(value)
                else:
                    view_records.append((si, value))
                    run.train_ms.append(ms)
            if progress:
                progress("train", si + 1, len(scenes))
        folds = scene_folds([sc.stem for sc in scenes], options.split)
        run.n_folds = len(folds)
        all_names: set[str] = set()
        jobs = []
        for fold in folds:
            train = set(fold.train)
            records = [r for si, r in view_records if si in train]
            if not records:
                run.notes.append(f"fold {fold.name}: no training view; skipped")
                continue
            known = {r.name for r in records}
            all_names |= known
            run.n_train_views.append(len(records))
            jobs.append((fold, records, known))
        n_tested = 0
        if pool is not None and voter is None:
            # Folds are independent: recognised in the workers, scored here in fold order.
            results = pool.map(_recognize_fold_worker, [(fold.test, records) for fold, records, _ in jobs])
            for (fold, _, known), fold_results in zip(jobs, results):
                for si, result in zip(fold.test, fold_results):
                    _test_scene(run, None, scenes[si], known, fold.name, options, None, result=result)
                    n_tested += 1
                    if progress:
                        progress("test", n_tested, len(scenes))
        else:
            for fold, records, known in jobs:
                recognizer = _recognizer(_build_models(records), options)
                for si in fold.test:
                    _test_scene(run, recognizer, scenes[si], known, fold.name, options, voter)
                    n_tested += 1
                    if progress:
                        progress("test", n_tested, len(scenes))
    finally:
        if pool is not None:
            pool.shutdown()
    run.model_names = sorted(all_names)
    return run


def _describe_scene(stem: str, path: Path, frame: Frame, truths: list[GTObject], plane: np.ndarray | None,
                    options: EvalOptions) -> list[tuple[str, Any, float]]:
    """("view", ViewRecord, ms) for each trainable annotated object of a scene, ("note", text, 0)
    for those that cannot be described."""
    out: list[tuple[str, Any, float]] = []
    for gi, g in enumerate(truths):
        if g.listed_unknown or g.name in options.unknown:
            continue
        if g.indices is None or len(g.indices) < MIN_VIEW_POINTS:
            out.append(("note", f"{stem}: {g.name} has {g.n_points} valid points; not a training view", 0.0))
            continue
        t = time.perf_counter()
        try:
            rec = _describe(frame.select(g.indices), name=g.name, category=g.category or g.name,
                            color=g.color, source=f"{path}#{gi}", table=plane, options=options)
        except InputError as exc:
            out.append(("note", f"{stem}: {g.name} not described ({exc.message})", 0.0))
            continue
        out.append(("view", rec, (time.perf_counter() - t) * 1e3))
    return out


# Worker-process state (set once per worker by the pool initializer; fork shares the loaded scenes).
_WORKER: dict[str, Any] = {}


def _init_worker(scenes: list[_Scene], options: EvalOptions, models: Any = None) -> None:
    die_with_parent()  # a killed `evaluate --jobs` leaves no workers behind
    _WORKER["scenes"] = scenes
    _WORKER["options"] = options
    _WORKER["models"] = models
    _WORKER["recognizer"] = None


def _describe_scene_worker(si: int) -> list[tuple[str, Any, float]]:
    sc: _Scene = _WORKER["scenes"][si]
    return _describe_scene(sc.stem, sc.path, sc.frame, sc.truths, sc.plane, _WORKER["options"])


def _recognize_fold_worker(task: tuple[list[int], list | None]) -> list[tuple[list, dict]]:
    """Recognise scenes ``test`` with models built from ``records`` (a fold), or with the worker's
    shared database models when ``records`` is None."""
    test, records = task
    options: EvalOptions = _WORKER["options"]
    if records is not None:
        recognizer = _recognizer(_build_models(records), options)
    else:
        if _WORKER["recognizer"] is None:
            _WORKER["recognizer"] = _recognizer(_WORKER["models"], options)
        recognizer = _WORKER["recognizer"]
    out = []
    for si in test:
        sc: _Scene = _WORKER["scenes"][si]
        seg = gt_segmentation(sc.frame, sc.truths, sc.plane) if options.gt_masks else None
        result = recognizer.recognize(sc.frame, segmentation=seg)
        out.append((list(result.detections), dict(result.ms)))
    return out


def _open_pool(scenes: list[_Scene], options: EvalOptions, models: Any = None) -> Any:
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    return ProcessPoolExecutor(max_workers=options.n_jobs, mp_context=ctx, initializer=_init_worker,
                               initargs=(scenes, options, models))


def _test_scene(run: EvaluationRun, recognizer: Any, sc: _Scene, known: set[str], fold: str,
                options: EvalOptions, voter: Any, result: tuple[list, dict] | None = None) -> None:
    if result is None:
        seg = gt_segmentation(sc.frame, sc.truths, sc.plane) if options.gt_masks else None
        res = recognizer.recognize(sc.frame, segmentation=seg)
        dets, ms = list(res.detections), dict(res.ms)
    else:
        dets, ms = result
    if voter is not None:
        dets = _apply_vote(voter, dets, sc.frame.points)
    d_rec, t_rec = score_frame(sc.stem, dets, sc.truths, known, fold=fold, valid=sc.frame.finite_mask,
                               points=sc.frame.points, criteria=options.criteria,
                               first_detection=len(run.detections))
    run.detections.extend(d_rec)
    run.truths.extend(t_rec)
    run.frame_ms.append({"load": sc.load_ms, **{k: float(v) for k, v in ms.items()}})
    run.n_frames += 1


# ---------------------------------------------------------------------------------------------------
# View datasets


@dataclass
class _View:
    obj: str
    position: int
    path: Path
    frame: Frame
    load_ms: float


def _view_truth(obj: str, frame: Frame) -> GTObject:
    idx = np.flatnonzero(frame.finite_mask).astype(np.int64)
    centroid = frame.points[idx].astype(np.float64).mean(axis=0) if len(idx) else None
    return GTObject(name=obj, category="", color="", visibility="", support="", indices=idx, mask=None,
                    bbox=None, centroid=centroid, pose=None, listed_unknown=False,
                    annotation=ObjectAnnotation(name=obj))


def _evaluate_views(root: Path, models: Any, options: EvalOptions, progress: Progress | None
                    ) -> EvaluationRun:
    ds = open_view_dataset(root)
    if options.split is not None:
        view_folds({}, options.split)  # a scene-dataset split fails here, before loading
    run = EvaluationRun(kind="views", dataset=root, method=options.method,
                        split=None if options.split is None else str(options.split), groundtruth=None,
                        vote=options.vote, unknown=sorted(options.unknown))
    missing = sorted(set(options.unknown) - set(ds.objects))
    if missing:
        raise InputError(f"--unknown names objects not in the dataset: {', '.join(missing)} "
                         f"(objects: {', '.join(sorted(ds.objects))})", root)
    if options.gt_masks:
        run.notes.append("--gt-masks has no effect on a view dataset (each view is one object)")
    views: dict[str, list[_View]] = {}
    total = sum(len(v) for v in ds.objects.values())
    done = 0
    for obj, paths in ds.objects.items():
        for path in paths:
            done += 1
            t = time.perf_counter()
            try:
                frame = load_frame(path).dropna()
            except InputError as exc:
                run.notes.append(f"skipped {path.relative_to(root)}: {exc.message}")
                continue
            lst = views.setdefault(obj, [])
            lst.append(_View(obj, len(lst), path, frame, (time.perf_counter() - t) * 1e3))
            if progress:
                progress("load", done, total)
    if not views:
        raise InputError("no readable views", root)
    by_key = {(v.obj, v.position): v for lst in views.values() for v in lst}
    voter = None
    if options.vote and options.vote > 1:
        run.notes.append("--vote applies to frame sequences (scene datasets); each view is scored alone")

    if options.split is None:
        known = set(str(n) for n in models.names) - set(options.unknown)
        if options.unknown:
            models = models.subset(np.array([n not in options.unknown for n in models.names]))
        recognizer = _recognizer(models, options)
        run.n_folds, run.model_names, run.n_train_views = 1, sorted(known), [len(models)]
        tests = list(by_key)
        for k, key in enumerate(tests):
            _test_view(run, recognizer, by_key[key], known, "db", options, voter)
            if progress:
                progress("test", k + 1, len(tests))
        return run

    folds = view_folds({k: len(v) for k, v in views.items()}, options.split, set(options.unknown))
    run.n_folds = len(folds)
    needed = sorted({key for f in folds for key in f.train})
    records: dict[tuple[str, int], Any] = {}
    for k, key in enumerate(needed):
        v = by_key[key]
        if len(v.frame) < MIN_VIEW_POINTS:
            run.notes.append(f"{v.path.relative_to(root)}: {len(v.frame)} points; not a training view")
            continue
        t = time.perf_counter()
        try:
            records[key] = _describe(v.frame, name=v.obj, category=v.obj, color="", source=str(v.path),
                                     table=None, options=options)
        except InputError as exc:
            run.notes.append(f"{v.path.relative_to(root)} not described ({exc.message})")
            continue
        run.train_ms.append((time.perf_counter() - t) * 1e3)
        if progress:
            progress("train", k + 1, len(needed))
    all_names: set[str] = set()
    n_tests = sum(len(f.test) for f in folds)
    n_done = 0
    for fold in folds:
        train = [records[key] for key in fold.train if key in records]
        if not train:
            run.notes.append(f"fold {fold.name}: no training view; skipped")
            continue
        fold_models = _build_models(train)
        known = {r.name for r in train}
        all_names |= known
        run.n_train_views.append(len(train))
        recognizer = _recognizer(fold_models, options)
        for key in fold.test:
            _test_view(run, recognizer, by_key[key], known, fold.name, options, voter)
            n_done += 1
            if progress:
                progress("test", n_done, n_tests)
    run.model_names = sorted(all_names)
    return run


def _test_view(run: EvaluationRun, recognizer: Any, v: _View, known: set[str], fold: str,
               options: EvalOptions, voter: Any) -> None:
    result = recognizer.recognize(v.frame, segment=False)
    dets = list(result.detections)
    truth = _view_truth(v.obj, v.frame)
    d_rec, t_rec = score_frame(f"{v.obj}/{v.path.stem}", dets, [truth], known, fold=fold,
                               points=v.frame.points, criteria=options.criteria,
                               first_detection=len(run.detections))
    run.detections.extend(d_rec)
    run.truths.extend(t_rec)
    run.frame_ms.append({"load": v.load_ms, **{k: float(val) for k, val in result.ms.items()}})
    run.n_frames += 1
