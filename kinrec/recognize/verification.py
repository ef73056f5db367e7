"""Global hypothesis verification (Aldoma, Tombari, Di Stefano, Vincze, ECCV 2012).

Chooses the subset of pose hypotheses that best explains the scene, minimising

    cost(x) = - sum_p max_{h in x} e_h(p)              (scene points explained)
              + lam * sum_{h in x} |outliers_h|          (model points with no scene support)
              + sum_p max(0, #{h in x explaining p} - 1)  (points explained twice)
              + clutter_w * sum_p clutter_x(p)          (unexplained scene points near an active model)
              + n_active                                (a cost per hypothesis)

with e_h(p) = (1 - d^2/eps^2) * |n_p . n_h(p)|. Solved by local search over the on/off vector
(single flips, from all-active and from empty, best result kept). Not PCL 1.13's
``GlobalHypothesesVerification``, which rejects everything (docs/algorithms.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from kinrec.frame import Intrinsics
from kinrec.geometry import transform_points
from kinrec.recognize.config import VerificationConfig, VfhConfig

__all__ = ["PosedHypothesis", "SceneDepth", "VerificationConfig", "verify"]


@dataclass
class SceneDepth:
    """The scene's depth image, for occlusion reasoning: z (H, W) float32 metres (NaN: no reading)
    and the intrinsics (fx, fy, cx, cy) that project camera points onto it."""

    z: np.ndarray
    fx: float
    fy: float
    cx: float
    cy: float

    def visible(self, points: np.ndarray, tolerance: float) -> np.ndarray:
        """(N,) bool: points the sensor should have seen, i.e. not hidden behind a nearer scene
        surface and not on a pixel without a reading (Aldoma et al.'s occlusion test)."""
        p = np.asarray(points, dtype=np.float64)
        h, w = self.z.shape
        z = p[:, 2]
        uv = Intrinsics(self.fx, self.fy, self.cx, self.cy, w, h).project(p)
        with np.errstate(invalid="ignore"):
            u, v = np.round(uv).astype(np.int64).T
        inside = (z > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        out = np.zeros(len(p), dtype=bool)
        zs = self.z[v[inside], u[inside]]
        out[inside] = np.isfinite(zs) & (zs >= z[inside] - tolerance)
        return out


@dataclass
class PosedHypothesis:
    """A model view cloud (M, 3) with normals (M, 3) placed in the scene by ``pose`` (4, 4)."""

    cloud: np.ndarray
    normals: np.ndarray | None
    pose: np.ndarray


def _terms(hyps: list[PosedHypothesis], scene: np.ndarray, scene_normals: np.ndarray | None,
           cfg: VerificationConfig, eps: float, depth: SceneDepth | None = None
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per hypothesis: explained weight per scene point (H, S), outlier counts (H,), clutter mask (H, S)."""
    tree = cKDTree(scene)
    s = len(scene)
    explained = np.zeros((len(hyps), s))
    near = np.zeros((len(hyps), s), dtype=bool)
    outliers = np.zeros(len(hyps))
    for i, h in enumerate(hyps):
        moved = transform_points(h.pose, h.cloud)
        d, j = tree.query(moved, k=1, distance_upper_bound=eps)
        ok = np.isfinite(d)
        unexplained = ~ok
        if depth is not None:
            unexplained &= depth.visible(moved, cfg.occlusion_tolerance)
        outliers[i] = np.count_nonzero(unexplained)
        w = 1.0 - (d[ok] / eps) ** 2
        if scene_normals is not None and h.normals is not None:
            nm = h.normals[ok] @ h.pose[:3, :3].T
            w = w * np.abs(np.einsum("ij,ij->i", nm, scene_normals[j[ok]]))
        np.maximum.at(explained[i], j[ok], w)
        mtree = cKDTree(moved)
        dn, _ = mtree.query(scene, k=1, distance_upper_bound=cfg.clutter_radius)
        near[i] = np.isfinite(dn)
    clutter = near & (explained <= 0)
    return explained, outliers, clutter


def _cost(x: np.ndarray, explained: np.ndarray, outliers: np.ndarray, clutter: np.ndarray,
          cfg: VerificationConfig) -> float:
    if not x.any():
        return 0.0
    e = explained[x]
    exp_any = e.max(axis=0)
    multi = np.maximum((e > 0).sum(axis=0) - 1, 0)
    clut = clutter[x].any(axis=0) & (exp_any <= 0)
    return float(-exp_any.sum() + cfg.outlier_weight * outliers[x].sum() + multi.sum()
                 + cfg.clutter_weight * clut.sum() + cfg.hypothesis_cost * x.sum())


def verify(hyps: list[PosedHypothesis], scene: np.ndarray, scene_normals: np.ndarray | None = None,
           config: VerificationConfig | None = None, depth: SceneDepth | None = None, *,
           inlier_distance: float | None = None) -> np.ndarray:
    """Which hypotheses to keep.

    hyps: posed model views; scene: (S, 3) float32 scene points (e.g. the objects' 5 mm voxels);
    scene_normals: (S, 3) or None; depth: the scene's depth image, so that model points hidden
    behind other surfaces (or where the sensor had no reading) are not counted as outliers.
    inlier_distance: eps (m) of e_h(p); None: ``VfhConfig``'s default (the one definition).
    Returns (H,) bool.
    """
    cfg = config or VerificationConfig()
    eps = VfhConfig().inlier_distance if inlier_distance is None else inlier_distance
    if not hyps:
        return np.zeros(0, dtype=bool)
    explained, outliers, clutter = _terms(hyps, scene, scene_normals, cfg, eps, depth)
    best_x, best_c = None, np.inf
    for start in (np.ones(len(hyps), bool), np.zeros(len(hyps), bool)):
        x, c = start.copy(), _cost(start, explained, outliers, clutter, cfg)
        improved = True
        while improved:
            improved = False
            for i in range(len(hyps)):
                x[i] = ~x[i]
                ci = _cost(x, explained, outliers, clutter, cfg)
                if ci < c - 1e-9:
                    c, improved = ci, True
                else:
                    x[i] = ~x[i]
        if c < best_c:
            best_x, best_c = x.copy(), c
    return best_x
