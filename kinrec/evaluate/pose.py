"""Pose errors of named detections against ground-truth 6-DoF poses (ADD, ADD-S / diameter).

A recogniser's detection pose maps the *matched training view's* cloud into the scene (``vfh``:
CRH + ICP, ``Hypothesis.pose``); the view's own object pose (``ModelViews.poses``: model -> that
view's camera, e.g. a rendered view's ``_pose.json`` or a scene's ground-truth pose) turns it into
a model pose comparable with the ground truth's ``cam_R_m2c`` / ``cam_t_m2c``::

    T_est(model -> scene camera) = T_det(view camera -> scene camera) @ T_view(model -> view camera)

The model points and diameter come from what the models store, not from a mesh: every posed
training view's cloud mapped into the object frame (``T_view^-1``), so the figures work for any
dataset with poses. Errors (``kinrec.evaluate.pose_error``): ADD-S and ADD in metres and relative
to the diameter; a pose is right when ADD-S < 10 % of the diameter (Hinterstoisser et al. 2012).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from kinrec.evaluate.pose_error import add, adds, diameter, mspd, mssd
from kinrec.geometry import rigid_inverse, transform_points

POSE_RECALL_FRACTION = 0.1  # ADD-S < 10 % of the diameter (Hinterstoisser et al., ACCV 2012)
MODEL_POINTS = 2000  # points per model for ADD(-S): the k-d tree query stays ~1 ms per detection
# Statistical outlier removal of the views' union before its diameter (PCL's StatisticalOutlierRemoval,
# Rusu et al. 2008; Open3D's tutorial values): a segmented view keeps a few mixed pixels trailing
# behind its outline, and a single one would set the diameter. Two passes: in the first, a trail's
# points keep each other's neighbour distances short. Measured on rendered scenes (three per object,
# 320 x 240 and 640 x 480): can 0.52 / 0.40 m raw, 0.172 / 0.148 m after one pass, 0.139 / 0.136 m
# after two; the mesh's 0.133 m (box 0.225-0.228 for 0.227, mug 0.133-0.138 for 0.130).
SOR_NEIGHBOURS, SOR_STD_RATIO, SOR_PASSES = 20, 2.0, 2


@dataclass(frozen=True)
class ObjectModel:
    """One object's points in its model frame and its diameter.

    Attributes:
        points: (N, 3) float64 model-frame points (a fixed-seed subsample of the posed views' clouds
            after statistical outlier removal).
        diameter: largest distance between two of those filtered points (m), over all of them.
        n_views: posed training views that gave the points.
    """

    points: np.ndarray
    diameter: float
    n_views: int


@dataclass(frozen=True)
class PoseError:
    """The pose errors of one detection: ADD-S, ADD and BOP's MSSD in metres, MSPD in pixels (None
    without the camera), and the model's diameter."""

    adds_m: float
    add_m: float
    diameter_m: float
    mssd_m: float = float("nan")
    mspd_px: float | None = None

    @property
    def correct(self) -> bool:
        """ADD-S below ``POSE_RECALL_FRACTION`` of the diameter."""
        return bool(self.adds_m < POSE_RECALL_FRACTION * self.diameter_m)


def object_models(names: Sequence[str], clouds: Sequence[np.ndarray], view_poses: Sequence[np.ndarray | None],
                  max_points: int = MODEL_POINTS, seed: int = 0) -> dict[str, ObjectModel]:
    """Model-frame points of each object from its posed training views.

    names: (V,) view names; clouds: V arrays (M_i, 3), each view's cloud in its camera frame;
    view_poses: V (4, 4) model -> view camera transforms, or None / NaN for an unposed view (left out).
    Returns name -> ``ObjectModel`` for the names with at least one posed view (the union of the
    views' model-frame points, statistical outliers removed).
    """
    parts: dict[str, list[np.ndarray]] = {}
    for name, cloud, pose in zip(names, clouds, view_poses):
        if pose is None or not np.isfinite(pose).all() or not len(cloud):
            continue
        parts.setdefault(str(name), []).append(transform_points(rigid_inverse(np.asarray(pose, np.float64)),
                                                                np.asarray(cloud, np.float64)))
    import open3d as o3d

    rng = np.random.default_rng(seed)
    out = {}
    for name, chunks in parts.items():
        pts = np.concatenate(chunks).astype(np.float64)
        for _ in range(SOR_PASSES):
            if len(pts) <= SOR_NEIGHBOURS:
                break
            _, keep = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)).remove_statistical_outlier(
                SOR_NEIGHBOURS, SOR_STD_RATIO)
            pts = pts[np.asarray(keep, dtype=np.int64)]
        sample = pts if len(pts) <= max_points else pts[np.sort(rng.choice(len(pts), max_points, replace=False))]
        out[name] = ObjectModel(points=sample, diameter=diameter(pts), n_views=len(chunks))
    return out


def object_models_of(models) -> dict[str, ObjectModel]:  # noqa: ANN001 - a kinrec.db.views.ModelViews
    """``object_models`` over a ``ModelViews`` (a database or a fold's training views); {} for
    models that keep no poses or clouds."""
    if getattr(models, "poses", None) is None or not hasattr(models, "cloud"):
        return {}
    poses = np.asarray(models.poses, np.float64)
    # Only the posed views' clouds are read: with clouds read on demand each read is a file access.
    posed = np.flatnonzero(np.isfinite(poses.reshape(len(poses), -1)).all(axis=1)) if len(poses) else []
    return object_models([str(models.names[i]) for i in posed], [models.cloud(int(i)) for i in posed],
                         [poses[i] for i in posed])


def estimated_model_pose(detection, view_poses: np.ndarray) -> np.ndarray | None:  # noqa: ANN001 - Detection
    """(4, 4) model -> camera estimate of a detection, or None.

    detection: a ``kinrec.recognize.detection.Detection`` whose ``pose`` is its best hypothesis'
    (matched view -> camera); view_poses: (V, 4, 4) model -> view camera per model view (NaN:
    unknown). None when the detection has no pose or its view's pose is unknown.
    """
    if detection.pose is None:
        return None
    hyp = next((h for h in detection.hypotheses if h.pose is not None and np.allclose(h.pose, detection.pose)),
               None)
    if hyp is None or not 0 <= hyp.view_id < len(view_poses) or not np.isfinite(view_poses[hyp.view_id]).all():
        return None
    return np.asarray(detection.pose, np.float64) @ np.asarray(view_poses[hyp.view_id], np.float64)


def pose_error(pose_est: np.ndarray, pose_gt: np.ndarray, model: ObjectModel,
               camera_k: np.ndarray | None = None) -> PoseError:
    """ADD-S, ADD, MSSD (m) and, given the (3, 3) camera matrix, MSPD (px) of an estimated model pose
    against the ground truth's, over the model's points (no symmetries are known for stored models:
    MSSD/MSPD treat every object as asymmetric, ADD-S is the symmetry-blind bound)."""
    return PoseError(adds_m=adds(pose_est, pose_gt, model.points), add_m=add(pose_est, pose_gt, model.points),
                     diameter_m=model.diameter, mssd_m=mssd(pose_est, pose_gt, model.points),
                     mspd_px=None if camera_k is None else mspd(pose_est, pose_gt, model.points, camera_k))


def truth_pose(truth) -> np.ndarray | None:  # noqa: ANN001 - a kinrec.io.groundtruth.GTObject
    """(4, 4) model -> camera ground-truth pose of an object: its ``pose``, else BOP's ``cam_R_m2c``
    (row-major 3 x 3) and ``cam_t_m2c`` (mm) kept among the annotation's extra keys; None without."""
    if truth.pose is not None:
        return np.asarray(truth.pose, np.float64)
    extra = getattr(getattr(truth, "annotation", None), "extra", None) or {}
    try:
        r = np.asarray(extra["cam_R_m2c"], np.float64).reshape(3, 3)
        t = np.asarray(extra["cam_t_m2c"], np.float64).reshape(3) / 1000.0
    except (KeyError, TypeError, ValueError):
        return None
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = r, t
    return pose if np.isfinite(pose).all() else None
