"""Run an evaluation: load the dataset, train per fold (or use a database), recognise every test
frame and score it. The result (``EvaluationRun``) holds per-detection and per-object records;
``kinrec.evaluate.report`` turns them into figures."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from concurrent.futures import Executor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from kinrec.db.views import ModelViews, ViewRecord
from kinrec.errors import InputError
from kinrec.evaluate.matching import MatchCriteria
from kinrec.evaluate.pose import ObjectModel, estimated_model_pose, object_models, object_models_of, truth_pose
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
from kinrec.io import load_frame
from kinrec.io.groundtruth import GTObject, ObjectAnnotation, gt_objects, load_groundtruth
from kinrec.io.naming import frame_stem
from kinrec.recognize import RecognitionResult, describe_view, make_recognizer
from kinrec.recognize.config import DescribeConfig
from kinrec.recognize.detection import Detection
from kinrec.recognize.parallel import open_executor
from kinrec.recognize.registry import DEFAULT_METHOD, get_method, method_descriptors
from kinrec.recognize.training import build_models, table_plane, table_top_masks
from kinrec.recognize.voting import MultiFrameVote, renamed_by_vote, vote_detections
from kinrec.segment.config import SegmentConfig
from kinrec.segment.geometry import oriented_size
from kinrec.segment.types import SceneObject, Segmentation, TablePlane
from kinrec.workers import die_with_parent

MIN_VIEW_POINTS = 10  # describe_points' own minimum: fewer cannot be described

Progress = Callable[[str, int, int], None]  # (stage, done, total)


@dataclass
class EvalOptions:
    """What ``evaluate_dataset`` runs (the CLI's options)."""

    method: str = DEFAULT_METHOD  # a registered --method name
    split: Split | None = None
    unknown: frozenset[str] = frozenset()
    gt_masks: bool = False
    vote: int | None = None
    groundtruth: Path | None = None
    criteria: MatchCriteria = MatchCriteria()
    config: Any = None  # an instance of the method's config dataclass (Method.config; None: defaults)
    describe: DescribeConfig | None = None  # for training views and queries (None: defaults)
    segment_method: str = "auto"
    segment_config: SegmentConfig | None = None
    use_file_normals: bool = False
    n_jobs: int = 1  # worker processes for the test stage of scene folds (1: in this process)
    scheduler: str | None = None  # a Dask scheduler (tcp://HOST:8786) running the scene work instead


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


class FrameRecognizer(Protocol):
    """What the runner needs of a recogniser (``kinrec.recognize.Recognizer`` is one)."""

    def recognize(self, frame: Frame, *, segmentation: Segmentation | None = None,
                  segment: bool = True) -> RecognitionResult: ...


class ViewDescriber(Protocol):
    """Turns one training view (the object's points) into a database row."""

    def __call__(self, frame: Frame, *, name: str, category: str, color: str, source: str,
                 table: np.ndarray | None, options: EvalOptions) -> ViewRecord: ...


def describe_training_view(frame: Frame, *, name: str, category: str, color: str, source: str,
                           table: np.ndarray | None, options: EvalOptions) -> ViewRecord:
    """``describe_view`` with the evaluation's describe config and normal source, computing only the
    descriptors the evaluated method reads under its config (a fold's database serves that one method; ``fused``
    reads every one), as ``kinrec train --methods`` would store them."""
    method = get_method(options.method)
    keys = (None if method.uses_every_descriptor
            else method_descriptors((options.method,), {options.method: options.config}))
    return describe_view(frame, name=name, category=category, color=color, source=source,
                         config=options.describe, use_file_normals=options.use_file_normals, table=table,
                         keys=keys)


def registry_recognizer(models: ModelViews, options: EvalOptions) -> FrameRecognizer:
    """The registered method ``options.method`` over ``models`` (``make_recognizer``)."""
    return make_recognizer(options.method, models, options.config, describe=options.describe,
                           segment_method=options.segment_method, segment_config=options.segment_config)


@dataclass(frozen=True)
class Recognition:
    """How the runner turns training views into models and names frames: the registry's method
    by default (``registry_recognition``); a test passes its own."""

    describe: ViewDescriber
    build_models: Callable[[list[ViewRecord], EvalOptions], ModelViews]
    recognizer: Callable[[ModelViews, EvalOptions], FrameRecognizer]


def _fold_models(records: list[ViewRecord], options: EvalOptions) -> ModelViews:
    # The calibration of ``kinrec train`` (training.build_models), so folds score what a database would.
    return build_models(records, describe=options.describe, methods=(options.method,))


def registry_recognition() -> Recognition:
    return Recognition(describe=describe_training_view, build_models=_fold_models, recognizer=registry_recognizer)


def gt_segmentation(frame: Frame, truths: list[GTObject], plane: np.ndarray | None) -> Segmentation:
    """A ``Segmentation`` whose objects are the ground-truth masks (``--gt-masks``), object i =
    truths[i] (objects without points are left out); the table from ``table_labels`` when known."""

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


def evaluate_dataset(dataset: str | Path, *, models: ModelViews | None = None,
                     options: EvalOptions | None = None, progress: Progress | None = None,
                     recognition: Recognition | None = None) -> EvaluationRun:
    """Evaluate recognition on a dataset (see ``kinrec.evaluate.splits`` for kinds and splits).

    models: a ``ModelViews`` (e.g. ``ModelDB(path).load()``) to score on every frame; required
        when ``options.split`` is None, ignored otherwise (each fold builds its own in memory).
    recognition: how views are described, fold models built and frames named; default: the
        registered method ``options.method`` (``registry_recognition``).

    Raises ``InputError`` when no frame could be scored (an empty report would look like a result),
    unless ``options.unknown`` holds objects out (which may leave no fold a training view).
    """
    options = options or EvalOptions()
    recognition = recognition or registry_recognition()
    root = Path(dataset)
    if not root.exists():
        raise InputError("dataset not found", root)
    if options.split is None and models is None:
        raise InputError("give a model database (--db) or a --split to train per fold", root)
    t0 = time.perf_counter()
    if is_view_dataset(root):
        run = _evaluate_views(root, models, options, progress, recognition)
    else:
        run = _evaluate_scenes(root, models, options, progress, recognition)
    run.wall_s = time.perf_counter() - t0
    if not run.n_frames and not options.unknown:
        why = "; ".join(run.notes[:3])
        raise InputError(f"no frame could be scored{f' ({why})' if why else ''}", root)
    return run


# ---------------------------------------------------------------------------------------------------
# The test stage: one loop over an executor, for scene and view datasets, database or folds


@dataclass
class _Scene:
    stem: str
    path: Path
    frame: Frame
    truths: list[GTObject]
    plane: np.ndarray | None
    load_ms: float


@dataclass
class _View:
    obj: str
    position: int
    path: Path
    frame: Frame
    load_ms: float


@dataclass(frozen=True)
class _TestTask:
    """Frames ``items`` (indices into the tester's frames) recognised with the models of one fold."""

    fold: str
    items: tuple[int, ...]
    known: frozenset[str]
    records: tuple[ViewRecord, ...] | None  # the fold's training views; None: the database models


# (detections, stage ms, each detection's estimated model -> camera pose or None: kinrec.evaluate.pose)
FrameResult = tuple[list[Detection], dict[str, float], list[np.ndarray | None]]


class _Tester:
    """Recognises the frames of test tasks; lives in this process or, forked, in each worker."""

    def __init__(self, frames: list[_Scene] | list[_View], options: EvalOptions, recognition: Recognition,
                 models: ModelViews | None) -> None:
        self.frames = frames
        self.options = options
        self.recognition = recognition
        self.models = models
        self._db_recognizer: FrameRecognizer | None = None

    def recognizer(self, task: _TestTask) -> tuple[FrameRecognizer, ModelViews]:
        if task.records is not None:
            models = self.recognition.build_models(list(task.records), self.options)
            return self.recognition.recognizer(models, self.options), models
        assert self.models is not None
        if self._db_recognizer is None:  # one per process over the shared database
            self._db_recognizer = self.recognition.recognizer(self.models, self.options)
        return self._db_recognizer, self.models

    def run(self, task: _TestTask) -> list[FrameResult]:
        recognizer, models = self.recognizer(task)
        view_poses = getattr(models, "poses", None)
        out = []
        for i in task.items:
            item = self.frames[i]
            if isinstance(item, _View):
                result = recognizer.recognize(item.frame, segment=False)  # a view is one object
            else:
                seg = gt_segmentation(item.frame, item.truths, item.plane) if self.options.gt_masks else None
                result = recognizer.recognize(item.frame, segmentation=seg)
            dets = list(result.detections)
            out.append((dets, dict(result.ms),
                        [None if view_poses is None else estimated_model_pose(d, view_poses) for d in dets]))
        return out

    def describe_scene(self, si: int) -> list[tuple[ViewRecord | str, float]]:
        sc = self.frames[si]
        assert isinstance(sc, _Scene)
        return _describe_scene(sc, self.options, self.recognition.describe)


_TESTER: _Tester | None = None  # a worker process's tester (set by the pool initializer)


def _init_worker(tester: _Tester) -> None:
    global _TESTER
    die_with_parent()  # a killed `evaluate --jobs` leaves no workers behind
    _TESTER = tester


def _run_in_worker(task: _TestTask) -> list[FrameResult]:
    assert _TESTER is not None
    return _TESTER.run(task)


def _describe_in_worker(si: int) -> list[tuple[ViewRecord | str, float]]:
    assert _TESTER is not None
    return _TESTER.describe_scene(si)


@contextmanager
def _executor(tester: _Tester, n_jobs: int, scheduler: str | None = None) -> Iterator[tuple[Executor, bool]]:
    """(executor, in_process): a fork-started process pool whose workers share the loaded frames
    (each gets ``tester``), the Dask cluster at ``scheduler`` (each worker gets ``tester`` once), or
    the in-process executor for ``n_jobs <= 1`` (``kinrec.recognize.parallel``)."""
    with open_executor(n_jobs, scheduler, initializer=_init_worker, initargs=(tester,), fork=True) as pair:
        yield pair


def _run_tests(run: EvaluationRun, tester: _Tester, tasks: list[_TestTask], executor: Executor,
               in_process: bool, score: Callable[[int, FrameResult, _TestTask], None],
               progress: Progress | None) -> None:
    """Recognise every task's frames on ``executor`` and score them here, in task order (so a
    multi-frame vote sees the frames in sequence whichever process recognised them)."""
    total = sum(len(t.items) for t in tasks)
    done = 0
    results = executor.map(tester.run if in_process else _run_in_worker, tasks)
    for task, frame_results in zip(tasks, results):
        for i, result in zip(task.items, frame_results):
            score(i, result, task)
            done += 1
            if progress:
                progress("test", done, total)


def _database_tasks(n_frames: int, models: ModelViews, options: EvalOptions, n_jobs: int
                    ) -> tuple[list[_TestTask], ModelViews, frozenset[str]]:
    """Tasks scoring every frame against the database (its ``--unknown`` objects removed), in
    chunks of frames for the workers."""
    known = frozenset(str(n) for n in models.names) - set(options.unknown)
    if options.unknown:
        models = models.subset(np.array([n not in options.unknown for n in models.names]))
    size = 1 if n_jobs <= 1 else max(1, -(-n_frames // (2 * n_jobs)))
    tasks = [_TestTask("db", tuple(range(i, min(i + size, n_frames))), known, None)
             for i in range(0, n_frames, size)]
    return tasks, models, known


# ---------------------------------------------------------------------------------------------------
# Scene datasets


def _evaluate_scenes(root: Path, models: ModelViews | None, options: EvalOptions, progress: Progress | None,
                     recognition: Recognition) -> EvaluationRun:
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
    # Scenes are keyed by frame stem (000002 for 000002-color.png) or file stem (GroundTruth.scene).
    scene_paths = [p for p in ds.scenes if gt.scene(p) is not None]
    missing = [frame_stem(p) for p in ds.scenes if gt.scene(p) is None]
    if missing:
        run.notes.append(f"{len(missing)} scene(s) without ground truth not scored: "
                         f"{', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}")
    if not scene_paths:
        raise InputError(f"none of the {len(ds.scenes)} scenes is in the ground truth "
                         f"(keys are frame stems, e.g. {frame_stem(ds.scenes[0])!r})", ds.groundtruth)

    def object_masks(frame: Frame) -> list[np.ndarray]:  # gives box-only annotations their points
        return table_top_masks(frame, options.segment_method, options.segment_config)

    scenes: list[_Scene] = []
    for k, path in enumerate(scene_paths):
        t = time.perf_counter()
        frame = load_frame(path)
        load_ms = (time.perf_counter() - t) * 1e3
        sgt = gt.scene(path)
        assert sgt is not None
        scenes.append(_Scene(frame_stem(path), path, frame, gt_objects(frame, sgt, object_masks=object_masks),
                             table_plane(frame, sgt.table_labels), load_ms))
        if progress:
            progress("load", k + 1, len(scene_paths))
    voter = MultiFrameVote(window=options.vote) if options.vote and options.vote > 1 else None

    fold_models: dict[str, dict[str, ObjectModel]] = {}  # fold -> object models, for pose errors

    def score(si: int, result: FrameResult, task: _TestTask) -> None:
        if task.fold not in fold_models:
            fold_models[task.fold] = (object_models_of(tester.models) if task.records is None else object_models(
                [r.name for r in task.records], [r.cloud for r in task.records], [r.pose for r in task.records]))
            if not fold_models[task.fold] and any(truth_pose(t) is not None for c in scenes for t in c.truths):
                run.notes.append(f"fold {task.fold}: the ground truth has poses but no training view has one; "
                                 "no pose errors")
        _score_scene(run, scenes[si], result, task, options, voter, fold_models[task.fold])

    n_jobs = options.n_jobs if len(scenes) > 1 else 1
    tester = _Tester(scenes, options, recognition, None)
    if options.split is None:
        assert models is not None
        tasks, tester.models, known = _database_tasks(len(scenes), models, options, n_jobs)
        run.n_folds, run.model_names, run.n_train_views = 1, sorted(known), [len(tester.models)]
        with _executor(tester, n_jobs, options.scheduler) as (executor, in_process):
            _run_tests(run, tester, tasks, executor, in_process, score, progress)
        return run

    with _executor(tester, n_jobs, options.scheduler) as (executor, in_process):
        # Training views: every annotated object's mask, described once and shared by the folds.
        view_records: list[tuple[int, ViewRecord]] = []
        per_scene = executor.map(tester.describe_scene if in_process else _describe_in_worker,
                                 range(len(scenes)))
        for si, outcomes in enumerate(per_scene):
            for value, ms in outcomes:
                if isinstance(value, str):
                    run.notes.append(value)
                else:
                    view_records.append((si, value))
                    run.train_ms.append(ms)
            if progress:
                progress("train", si + 1, len(scenes))
        folds = scene_folds([sc.stem for sc in scenes], options.split)
        run.n_folds = len(folds)
        tasks = []
        for fold in folds:
            train = set(fold.train)
            records = tuple(r for si, r in view_records if si in train)
            if not records:
                run.notes.append(f"fold {fold.name}: no training view; skipped")
                continue
            run.n_train_views.append(len(records))
            tasks.append(_TestTask(fold.name, tuple(fold.test), frozenset(r.name for r in records), records))
        _run_tests(run, tester, tasks, executor, in_process, score, progress)
    run.model_names = sorted(set().union(*(t.known for t in tasks)))
    return run


def _describe_scene(sc: _Scene, options: EvalOptions, describe: ViewDescriber
                    ) -> list[tuple[ViewRecord | str, float]]:
    """(ViewRecord, ms) for each trainable annotated object of a scene, (note, 0) for those that
    cannot be described."""
    out: list[tuple[ViewRecord | str, float]] = []
    for gi, g in enumerate(sc.truths):
        if g.listed_unknown or g.name in options.unknown:
            continue
        if g.indices is None or len(g.indices) < MIN_VIEW_POINTS:
            out.append((f"{sc.stem}: {g.name} has {g.n_points} valid points; not a training view", 0.0))
            continue
        t = time.perf_counter()
        try:
            rec = describe(sc.frame.select(g.indices), name=g.name, category=g.category or g.name,
                           color=g.color, source=f"{sc.path}#{gi}", table=sc.plane, options=options)
            if rec.pose is None:  # the view's object pose (model -> this camera): pose errors need it
                rec.pose = truth_pose(g)
        except InputError as exc:
            out.append((f"{sc.stem}: {g.name} not described ({exc.message})", 0.0))
            continue
        out.append((rec, (time.perf_counter() - t) * 1e3))
    return out


def _score_scene(run: EvaluationRun, sc: _Scene, result: FrameResult, task: _TestTask, options: EvalOptions,
                 voter: MultiFrameVote | None, models: dict[str, ObjectModel] | None = None) -> None:
    dets, ms, model_poses = result
    if voter is not None:
        dets = renamed_by_vote(dets, vote_detections(voter, dets, sc.frame.points))
    d_rec, t_rec = score_frame(sc.stem, dets, sc.truths, set(task.known), fold=task.fold,
                               valid=sc.frame.finite_mask, points=sc.frame.points, criteria=options.criteria,
                               first_detection=len(run.detections), model_poses=model_poses,
                               object_models=models,
                               camera_k=None if sc.frame.intrinsics is None else sc.frame.intrinsics.K)
    run.detections.extend(d_rec)
    run.truths.extend(t_rec)
    run.frame_ms.append({"load": sc.load_ms, **{k: float(v) for k, v in ms.items()}})
    run.n_frames += 1


# ---------------------------------------------------------------------------------------------------
# View datasets


def _view_truth(obj: str, frame: Frame) -> GTObject:
    idx = np.flatnonzero(frame.finite_mask).astype(np.int64)
    centroid = frame.points[idx].astype(np.float64).mean(axis=0) if len(idx) else None
    return GTObject(name=obj, category="", color="", visibility="", support="", indices=idx, mask=None,
                    bbox=None, centroid=centroid, pose=None, listed_unknown=False,
                    annotation=ObjectAnnotation(name=obj))


def _evaluate_views(root: Path, models: ModelViews | None, options: EvalOptions, progress: Progress | None,
                    recognition: Recognition) -> EvaluationRun:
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
    flat = [v for lst in views.values() for v in lst]
    index = {(v.obj, v.position): i for i, v in enumerate(flat)}
    if options.vote and options.vote > 1:
        run.notes.append("--vote applies to frame sequences (scene datasets); each view is scored alone")

    def score(i: int, result: FrameResult, task: _TestTask) -> None:
        _score_view(run, flat[i], result, task, options)

    tester = _Tester(flat, options, recognition, None)
    if options.split is None:
        assert models is not None
        tasks, tester.models, known = _database_tasks(len(flat), models, options, 1)
        run.n_folds, run.model_names, run.n_train_views = 1, sorted(known), [len(tester.models)]
        with _executor(tester, 1) as (executor, in_process):  # views are quick: no worker processes
            _run_tests(run, tester, tasks, executor, in_process, score, progress)
        return run

    folds = view_folds({k: len(v) for k, v in views.items()}, options.split, set(options.unknown))
    run.n_folds = len(folds)
    needed = sorted({key for f in folds for key in f.train})
    records: dict[tuple[str, int], ViewRecord] = {}
    for k, key in enumerate(needed):
        v = flat[index[key]]
        if len(v.frame) < MIN_VIEW_POINTS:
            run.notes.append(f"{v.path.relative_to(root)}: {len(v.frame)} points; not a training view")
            continue
        t = time.perf_counter()
        try:
            records[key] = recognition.describe(v.frame, name=v.obj, category=v.obj, color="",
                                                source=str(v.path), table=None, options=options)
        except InputError as exc:
            run.notes.append(f"{v.path.relative_to(root)} not described ({exc.message})")
            continue
        run.train_ms.append((time.perf_counter() - t) * 1e3)
        if progress:
            progress("train", k + 1, len(needed))
    tasks = []
    for fold in folds:
        train = tuple(records[key] for key in fold.train if key in records)
        if not train:
            run.notes.append(f"fold {fold.name}: no training view; skipped")
            continue
        run.n_train_views.append(len(train))
        tasks.append(_TestTask(fold.name, tuple(index[key] for key in fold.test),
                               frozenset(r.name for r in train), train))
    with _executor(tester, 1) as (executor, in_process):
        _run_tests(run, tester, tasks, executor, in_process, score, progress)
    run.model_names = sorted(set().union(*(t.known for t in tasks)))
    return run


def _score_view(run: EvaluationRun, v: _View, result: FrameResult, task: _TestTask,
                options: EvalOptions) -> None:
    dets, ms, _ = result
    d_rec, t_rec = score_frame(f"{v.obj}/{v.path.stem}", dets, [_view_truth(v.obj, v.frame)], set(task.known),
                               fold=task.fold, points=v.frame.points, criteria=options.criteria,
                               first_detection=len(run.detections))
    run.detections.extend(d_rec)
    run.truths.extend(t_rec)
    run.frame_ms.append({"load": v.load_ms, **{k: float(val) for k, val in ms.items()}})
    run.n_frames += 1
