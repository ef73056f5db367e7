"""Pose hypotheses for one object: CRH roll candidates, ICP refinement (Open3D), and the symmetric
inlier score used to rank them (docs/algorithms.md: PCL's one-sided fitness favours small views)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from kinrec.features import crh_roll_candidates, roll_transform
from kinrec.geometry import transform_points

_reg = o3d.pipelines.registration


@dataclass
class Fit:
    """How well a posed model view explains a scene object.

    model_inliers: fraction of model points with a scene point within eps; scene_inliers: fraction
    of scene points with a model point within eps; rmse: of the inlier distances (m).
    """

    pose: np.ndarray
    model_inliers: float
    scene_inliers: float
    rmse: float

    @property
    def score(self) -> float:
        """Symmetric fit in [0, 1]: the geometric mean of the two inlier fractions."""
        return float(np.sqrt(self.model_inliers * self.scene_inliers))


def score_fit(pose: np.ndarray, model: np.ndarray, scene: np.ndarray, scene_tree: cKDTree,
              eps: float) -> Fit:
    """Symmetric inlier fractions of ``model`` (M, 3) moved by ``pose`` (4, 4) against ``scene`` (S, 3)."""
    moved = transform_points(pose, model)
    d_ms, _ = scene_tree.query(moved, k=1, distance_upper_bound=eps)
    in_m = np.isfinite(d_ms)
    d_sm, _ = cKDTree(moved).query(scene, k=1, distance_upper_bound=eps)
    in_s = np.isfinite(d_sm)
    rmse = float(np.sqrt(np.mean(d_ms[in_m] ** 2))) if in_m.any() else float(eps)
    return Fit(pose=pose, model_inliers=float(in_m.mean()), scene_inliers=float(in_s.mean()), rmse=rmse)


def _pcd(points: np.ndarray) -> o3d.geometry.PointCloud:
    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64)))


def icp(model: np.ndarray, scene_pcd: o3d.geometry.PointCloud, init: np.ndarray, *,
        max_correspondence: float, iterations: int) -> np.ndarray:
    """Point-to-point ICP (Open3D) of ``model`` (M, 3) onto the scene; returns the (4, 4) pose."""
    result = _reg.registration_icp(
        _pcd(model), scene_pcd, max_correspondence, init,
        _reg.TransformationEstimationPointToPoint(),
        _reg.ICPConvergenceCriteria(max_iteration=iterations))
    return np.asarray(result.transformation)


def subsample(points: np.ndarray, n: int) -> np.ndarray:
    """At most ``n`` of the (M, 3) points, evenly spread over the array (deterministic)."""
    if len(points) <= n:
        return points
    return points[np.linspace(0, len(points) - 1, n).astype(np.int64)]


def coarse_poses(model_sample: np.ndarray, model_centroid: np.ndarray, model_crh: np.ndarray,
                 scene_centroid: np.ndarray, scene_crh: np.ndarray, scene_tree: cKDTree, *,
                 n_rolls: int, eps: float) -> list[tuple[float, np.ndarray]]:
    """CRH roll hypotheses (model centroid onto the scene's, rolled about the camera axis), each with
    the fraction of (subsampled) model points it puts within ``eps`` of the scene, best first."""
    rolls = crh_roll_candidates(scene_crh, model_crh, max_candidates=n_rolls) or [(0.0, 1.0)]
    out = []
    for angle, _ in rolls:
        T = roll_transform(model_centroid, scene_centroid, angle)  # noqa: N806
        d, _ = scene_tree.query(transform_points(T, model_sample), k=1, distance_upper_bound=eps)
        out.append((float(np.isfinite(d).mean()), T))
    out.sort(key=lambda x: -x[0])
    return out
