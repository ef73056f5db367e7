"""Per-detection and per-object records of one evaluated frame: what was found, what it matched,
and whether its name was right. Everything in ``report.json`` and the metrics derive from these."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from kinrec.evaluate.matching import MatchCriteria, match_regions
from kinrec.evaluate.metrics import UNKNOWN, rotation_error, translation_error
from kinrec.evaluate.pose import ObjectModel, pose_error, truth_pose
from kinrec.io.groundtruth import GTObject

if TYPE_CHECKING:  # importing kinrec.recognize loads every pipeline; records need only the type
    from kinrec.recognize.detection import Detection


@dataclass
class DetectionRecord:
    """One detection, scored.

    Attributes:
        scene: the frame's stem (view datasets: ``<object>/<view stem>``); fold: the split fold.
        index: the detection's object index in its segmentation.
        truth: matched ground-truth name, or None (matches nothing); truth_known: the models know it.
        truth_category, visibility: of the matched object ("" when unmatched).
        predicted: reported name or ``unknown``; category: reported category.
        candidate: the best hypothesis' name even when rejected (for threshold sweeps), or None.
        correct: named, matched to a known object and the name is right (identity TP).
        candidate_correct: ``candidate`` names a known matched object rightly.
        confidence: in [0, 1]; distance: descriptor distance (None if not finite).
        distance_m: Euclidean distance of the detection's centroid from the sensor (m).
        matched, iou, criterion: matching outcome ("mask", "box", "centroid", or "").
        rotation_error_deg, translation_error_m: pose errors when both poses exist.
        adds_m, add_m, mssd_m, mspd_px, diameter_m: ADD-S, ADD, BOP's MSSD (m) and MSPD (px) of the
            estimated model pose, and the model's diameter
            (``kinrec.evaluate.pose``), for correctly named detections of objects with a
            ground-truth pose; adds_m is None when no model pose could be estimated.
        pose: (4, 4) as nested lists, when the recogniser gave one.
        ms: the detection's own timings.
    """

    scene: str
    fold: str
    index: int | None
    truth: str | None
    truth_known: bool
    truth_category: str
    visibility: str
    predicted: str
    category: str
    candidate: str | None
    correct: bool
    candidate_correct: bool
    confidence: float
    distance: float | None
    distance_m: float | None
    matched: bool
    iou: float | None
    criterion: str
    n_points: int
    rotation_error_deg: float | None = None
    translation_error_m: float | None = None
    pose: list | None = None
    ms: dict[str, float] | None = None
    adds_m: float | None = None
    add_m: float | None = None
    mssd_m: float | None = None
    mspd_px: float | None = None
    diameter_m: float | None = None

    def to_json(self) -> dict[str, Any]:
        return _clean(asdict(self))


@dataclass
class TruthRecord:
    """One ground-truth object (or test view) and what became of it.

    Attributes:
        scene, fold, name, category, visibility, support: from the ground truth.
        known: the models of this fold know the name; listed_unknown: the file lists it as unknown.
        distance_m: Euclidean distance of its centroid from the sensor; n_points: its valid points.
        detection: index of the matched detection in the report's ``detections`` list, or None.
        predicted: the matched detection's name, or ``missed``; correct: named rightly; iou.
    """

    scene: str
    fold: str
    name: str
    category: str
    visibility: str
    support: str
    known: bool
    listed_unknown: bool
    distance_m: float | None
    n_points: int
    detection: int | None
    predicted: str
    correct: bool
    iou: float | None

    def to_json(self) -> dict[str, Any]:
        return _clean(asdict(self))


def _clean(value: Any) -> Any:
    """JSON-safe: NaN/inf -> None, numpy scalars -> Python, rounded floats."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return round(float(value), 6) if np.isfinite(value) else None
    return value


def _finite(x: float | None) -> float | None:
    return float(x) if x is not None and np.isfinite(x) else None


def _add_pose_error(rec: DetectionRecord, pose_est: np.ndarray | None, gt: GTObject, model: ObjectModel,
                    camera_k: np.ndarray | None) -> None:
    pose_gt = truth_pose(gt)
    if pose_gt is None or not model.diameter > 0:  # no truth, or a model of one point
        return
    rec.diameter_m = model.diameter
    if pose_est is not None:
        err = pose_error(pose_est, pose_gt, model, camera_k)
        rec.adds_m, rec.add_m, rec.mssd_m, rec.mspd_px = err.adds_m, err.add_m, err.mssd_m, err.mspd_px


def _candidate(det: Detection) -> str | None:
    if det.name != UNKNOWN:
        return det.name
    return det.hypotheses[0].name if det.hypotheses else None


def score_frame(scene: str, detections: list[Detection], truths: list[GTObject], known_names: set[str], *,
                fold: str = "", valid: np.ndarray | None = None, points: np.ndarray | None = None,
                criteria: MatchCriteria = MatchCriteria(), first_detection: int = 0,
                model_poses: list[np.ndarray | None] | None = None,
                object_models: dict[str, ObjectModel] | None = None, camera_k: np.ndarray | None = None
                ) -> tuple[list[DetectionRecord], list[TruthRecord]]:
    """Match one frame's detections to its ground-truth objects and score every name.

    known_names: names the models of this fold were trained on (an object outside it is unknown).
    valid: (N,) bool finite points of the frame (masks count valid pixels only); points: (N, 3) the
        frame's points, for the centroid of a detection that has none.
    first_detection: index the first detection will have in the report's list (for TruthRecord).
    model_poses: per detection, its estimated (4, 4) model -> camera pose or None; object_models:
        name -> ``ObjectModel``; with both, correctly named objects with a ground-truth pose get
        ADD-S / ADD / MSSD (``kinrec.evaluate.pose``), and MSPD given ``camera_k`` (3, 3).
    """
    m = match_regions(detections, truths, valid=valid, criteria=criteria)
    det_records: list[DetectionRecord] = []
    for i, det in enumerate(detections):
        j = int(m.det_to_gt[i])
        gt = truths[j] if j >= 0 else None
        truth = gt.name if gt is not None else None
        known = gt is not None and gt.name in known_names and not gt.listed_unknown
        cand = _candidate(det)
        re = te = None
        if gt is not None and gt.pose is not None and det.pose is not None:
            re = rotation_error(det.pose[:3, :3], gt.pose[:3, :3])
            te = translation_error(det.pose[:3, 3], gt.pose[:3, 3])
        centroid = det.centroid
        if centroid is None and det.indices is not None and points is not None and len(det.indices):
            centroid = points[det.indices].astype(np.float64).mean(axis=0)
        det_records.append(DetectionRecord(
            scene=scene, fold=fold, index=det.index, truth=truth, truth_known=bool(known),
            truth_category=gt.category if gt is not None else "",
            visibility=gt.visibility if gt is not None else "",
            predicted=det.name, category=det.category, candidate=cand,
            correct=bool(known and det.name == truth), candidate_correct=bool(known and cand == truth),
            confidence=float(det.confidence), distance=_finite(det.distance),
            distance_m=None if centroid is None else float(np.linalg.norm(centroid)),
            matched=gt is not None, iou=_finite(m.iou[i]) if gt is not None else None,
            criterion=str(m.criterion[i, j]) if gt is not None else "",
            n_points=0 if det.indices is None else len(det.indices),
            rotation_error_deg=re, translation_error_m=te,
            pose=None if det.pose is None else np.asarray(det.pose, float).round(6).tolist(),
            ms={k: round(float(v), 3) for k, v in det.ms.items()} or None))
        if gt is not None and det_records[-1].correct and object_models and gt.name in object_models:
            _add_pose_error(det_records[-1], None if model_poses is None else model_poses[i], gt,
                            object_models[gt.name], camera_k)
    truth_records: list[TruthRecord] = []
    for j, gt in enumerate(truths):
        i = int(m.gt_to_det[j])
        det = detections[i] if i >= 0 else None
        known = gt.name in known_names and not gt.listed_unknown
        truth_records.append(TruthRecord(
            scene=scene, fold=fold, name=gt.name, category=gt.category, visibility=gt.visibility,
            support=gt.support, known=bool(known), listed_unknown=gt.listed_unknown,
            distance_m=gt.distance_m, n_points=gt.n_points,
            detection=first_detection + i if i >= 0 else None,
            predicted=det.name if det is not None else "missed",
            correct=bool(det is not None and known and det.name == gt.name),
            iou=_finite(m.iou[i]) if i >= 0 else None))
    return det_records, truth_records
