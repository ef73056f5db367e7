"""Pose-error metrics of 6-DoF object poses, one pure function each (after the BOP toolkit's
``bop_toolkit_lib/pose_error.py``, Hodaň et al., ECCV-W 2018 / BOP challenge 2019-2020).

A pose is a (4, 4) model -> camera rigid transform [R t; 0 1] (metres); ``points`` are (N, 3) model
points (the mesh's vertices or a surface sample). Estimated pose (R_e, t_e), ground truth (R_g, t_g):

- ``add`` — Hinterstoisser et al., ACCV 2012:
  e_ADD = mean_x || (R_e x + t_e) - (R_g x + t_g) ||
- ``adds`` (ADD-S / ADI) — Hinterstoisser et al. 2012, for symmetric objects:
  e_ADD-S = mean_x1 min_x2 || (R_e x1 + t_e) - (R_g x2 + t_g) ||
- ``mssd`` — Maximum Symmetry-Aware Surface Distance (BOP 2019, Drost et al. ICCV-W 2017):
  e_MSSD = min_{S in symmetries} max_x || (R_e x + t_e) - (R_g S x + t_g) ||   (S a model-frame 4x4)
- ``mspd`` — Maximum Symmetry-Aware Projection Distance (BOP 2019), in pixels with camera K:
  e_MSPD = min_S max_x || proj(K, R_e x + t_e) - proj(K, R_g S x + t_g) ||
- ``diameter``: the largest distance between two model points (BOP's model "diameter").
- ``recall_at``: the fraction of errors below ``fraction`` of the diameter (the usual ADD(-S) < 10 %
  of the diameter criterion, Hinterstoisser et al. 2012).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, cKDTree


def _moved(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    t = np.asarray(pose, dtype=np.float64)
    return np.asarray(points, dtype=np.float64) @ t[:3, :3].T + t[:3, 3]


def add(pose_est: np.ndarray, pose_gt: np.ndarray, points: np.ndarray) -> float:
    """Average Distance of model points (ADD), metres. points: (N, 3) model points."""
    return float(np.linalg.norm(_moved(pose_est, points) - _moved(pose_gt, points), axis=1).mean())


def adds(pose_est: np.ndarray, pose_gt: np.ndarray, points: np.ndarray) -> float:
    """Average distance to the closest model point (ADD-S / ADI), metres: each estimated point
    is matched to its nearest ground-truth point (a k-d tree), so symmetric poses score 0."""
    est, gt = _moved(pose_est, points), _moved(pose_gt, points)
    dist, _ = cKDTree(gt).query(est, k=1)
    return float(dist.mean())


def _symmetries(symmetries: np.ndarray | None) -> np.ndarray:
    return np.eye(4)[None] if symmetries is None else np.asarray(symmetries, dtype=np.float64).reshape(-1, 4, 4)


def mssd(pose_est: np.ndarray, pose_gt: np.ndarray, points: np.ndarray,
         symmetries: np.ndarray | None = None) -> float:
    """Maximum Symmetry-Aware Surface Distance, metres. symmetries: (S, 4, 4) model-frame
    transforms under which the object looks the same (None: identity only)."""
    est = _moved(pose_est, points)
    gt = np.asarray(pose_gt, dtype=np.float64)
    return float(min(np.linalg.norm(est - _moved(gt @ s, points), axis=1).max()
                     for s in _symmetries(symmetries)))


def _project(k: np.ndarray, p: np.ndarray) -> np.ndarray:
    uvw = p @ np.asarray(k, dtype=np.float64).T
    return uvw[:, :2] / uvw[:, 2:3]


def mspd(pose_est: np.ndarray, pose_gt: np.ndarray, points: np.ndarray, camera_k: np.ndarray,
         symmetries: np.ndarray | None = None) -> float:
    """Maximum Symmetry-Aware Projection Distance, pixels. camera_k: (3, 3) intrinsic matrix."""
    proj_est = _project(camera_k, _moved(pose_est, points))
    gt = np.asarray(pose_gt, dtype=np.float64)
    return float(min(np.linalg.norm(proj_est - _project(camera_k, _moved(gt @ s, points)), axis=1).max()
                     for s in _symmetries(symmetries)))


def diameter(points: np.ndarray) -> float:
    """Largest distance between two of the (N, 3) points (exact: over the convex hull's vertices)."""
    p = np.asarray(points, dtype=np.float64)
    if len(p) > 4:
        try:
            p = p[ConvexHull(p).vertices]
        except Exception:  # noqa: BLE001 - flat or degenerate point sets: use them all
            pass
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
    return float(d.max()) if len(p) else 0.0


def recall_at(errors: np.ndarray | list[float], model_diameter: float | np.ndarray,
              fraction: float = 0.1) -> float:
    """Fraction of errors below ``fraction`` x the model diameter (per error, or one for all).
    NaN errors (no pose estimated) count as misses. Returns 0 for no errors."""
    e = np.asarray(errors, dtype=np.float64)
    if e.size == 0:
        return 0.0
    ok = np.nan_to_num(e, nan=np.inf) < fraction * np.asarray(model_diameter, dtype=np.float64)
    return float(ok.mean())
