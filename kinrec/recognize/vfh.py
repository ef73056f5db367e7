"""The ``vfh`` pipeline, global 3D (Aldoma, Rusu et al., "CAD-model recognition and 6DOF pose
estimation using 3D cues", and Rusu et al. 2010, VFH): per segmented object

    VFH chi-square kNN -> CRH roll candidates -> ICP -> size constraints
    -> global hypothesis verification over the scene -> H-S colour match within the category.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import open3d as o3d

from kinrec.db.index import index_of
from kinrec.db.views import ModelViews
from kinrec.features import compare_hs
from kinrec.recognize.alignment import Fit, coarse_poses, icp, score_fit, subsample
from kinrec.recognize.calibration import calibrate_vfh
from kinrec.recognize.config import DescribeConfig, VfhConfig
from kinrec.recognize.description import ObjectDescription
from kinrec.recognize.detection import UNKNOWN, Detection, Hypothesis
from kinrec.recognize.knn import best_per_object, knn_with_category_rule, nearest_views
from kinrec.recognize.registry import Method, SceneContext, register
from kinrec.recognize.verification import PosedHypothesis, SceneDepth, verify


@dataclass
class _Candidate:
    view: int
    distance: float
    fit: Fit | None = None
    direct: bool = False  # accepted at once by its kNN distance (< accept): no verification


def _size_ok(obj_size: np.ndarray, model_size: np.ndarray, tol: float) -> bool:
    """Size constraint (grasping paper), one-sided: the object may be smaller than the model
    (occluded, partly segmented) but not larger by more than ``tol`` in width or height.
    ``model_size`` is the largest extent over all views of the model object, since single
    training views may themselves be partial."""
    w, h = obj_size[0], obj_size[2]
    mw, mh = model_size[0], model_size[2]
    if min(mw, mh) <= 0:
        return True
    return bool(w <= (1 + tol) * mw and h <= (1 + tol) * mh)


class VfhPipeline:
    """Recognise described objects against a ``ModelViews`` set (see module docstring)."""

    def __init__(self, models: ModelViews, config: VfhConfig | None = None,
                 describe: DescribeConfig | None = None) -> None:
        self.models = models
        self.cfg = config or VfhConfig()
        self.describe_cfg = describe or DescribeConfig()
        key = "vfh" if self.describe_cfg.binning == "paper" else "vfh_pcl"
        self.matrix = models.descriptors[key]
        self.key = key
        self.index = index_of(models, key)  # approximate kNN above IndexConfig.min_views views
        # Largest [width, depth, height] over each object's views, for the size constraint.
        self.object_size = {str(n): models.sizes[models.names == n].max(axis=0) for n in np.unique(models.names)}
        stats = models.stats
        self.accept = self.cfg.accept_distance if self.cfg.accept_distance is not None else stats.get(
            "vfh_accept", 40.0)
        self.reject = self.cfg.reject_distance if self.cfg.reject_distance is not None else stats.get(
            "vfh_reject", 200.0)
        self.unknown_confidence = self.cfg.unknown_confidence

    # -- per object ---------------------------------------------------------------------------
    def hypotheses(self, obj: ObjectDescription) -> tuple[list[_Candidate], dict[str, float]]:
        """Candidates for one object, refined and ranked best first (fit score, then distance)."""
        cfg, m = self.cfg, self.models
        ms: dict[str, float] = {}
        t0 = time.perf_counter()
        order, dists = nearest_views(obj.descriptors[self.key], self.matrix, self.index, m.view_ids,
                                     cfg.k)
        rank = np.empty(len(m), dtype=np.int64)  # an index gives only the head of the order
        rank[order] = np.arange(len(order))
        views = list(knn_with_category_rule(order, m.categories, cfg.k, cfg.category_rule))
        for v in best_per_object(order, m.names, cfg.candidates_per_object, cfg.max_objects):
            if v not in views:
                views.append(int(v))
        cands = [_Candidate(int(v), float(dists[rank[v]])) for v in views]
        ms["knn"] = (time.perf_counter() - t0) * 1e3
        if not cands or cands[0].distance > self.reject:
            return cands, ms
        if cands[0].distance < self.accept:
            # Grasping paper: a distance this small is accepted at once; ICP only gives its pose.
            cands = [cands[0]]
            cands[0].direct = True
        t0 = time.perf_counter()
        scene_pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(obj.cloud.astype(np.float64)))
        # Sizes are comparable only when measured above a table (a pre-segmented view may be rolled).
        sized = cands if not obj.on_table or cands[0].direct else [
            c for c in cands if _size_ok(obj.size, self.object_size[str(m.names[c.view])], cfg.size_tolerance)]
        # CRH rolls scored without ICP on a subsample; only the best few views go on to ICP.
        coarse = []
        for c in sized:
            sample = subsample(m.cloud(c.view), cfg.icp_points)
            rolls = coarse_poses(sample, m.centroids[c.view], m.descriptors["crh"][c.view],
                                 obj.centroid, obj.descriptors["crh"], obj.tree,
                                 n_rolls=cfg.roll_candidates, eps=cfg.inlier_distance)
            coarse.append((rolls[0][0], c, sample, rolls[0][1]))
        coarse.sort(key=lambda x: -x[0])
        kept = []
        for _, c, sample, init in coarse[:cfg.icp_views]:
            pose = icp(sample, scene_pcd, init, max_correspondence=cfg.icp_max_correspondence,
                       iterations=cfg.icp_iterations)
            c.fit = score_fit(pose, m.cloud(c.view), obj.cloud, obj.tree, cfg.inlier_distance)
            kept.append(c)
        ms["crh_icp"] = (time.perf_counter() - t0) * 1e3
        kept.sort(key=lambda c: (-c.fit.score, c.distance))
        return kept, ms

    def _colour_name(self, obj: ObjectDescription, survivors: list[_Candidate]) -> tuple[int, float, float]:
        """Name the object within the geometrically plausible categories by colour.

        Every instance of a category with a surviving hypothesis competes, scored
        ``w * (1 - Bhattacharyya(H-S)) + (1 - w) * G(category)`` where G is the category's best
        geometric fit: geometry decides the category, colour the instance (grasping paper), so an
        unknown brand of a known shape still gets its category. Returns (view, score, colour sim).
        """
        m = self.models
        geo: dict[str, float] = {}
        for c in survivors:
            cat = str(m.categories[c.view])
            geo[cat] = max(geo.get(cat, 0.0), c.fit.score if c.fit is not None else 0.0)
        q = obj.descriptors["hs_hist"]
        has_colour = "hs_hist" in m.descriptors and q.any()
        w = self.cfg.color_weight if has_colour else 0.0
        best_view, best_val, best_sim = survivors[0].view, -np.inf, float("nan")
        rows = np.flatnonzero(np.isin(m.categories, list(geo)))
        for r in rows:
            sim = 1.0 - compare_hs(q, m.descriptors["hs_hist"][r], "bhattacharyya") if has_colour else 0.0
            val = w * sim + (1 - w) * geo[str(m.categories[r])]
            if val > best_val:
                best_view, best_val, best_sim = int(r), float(val), float(sim)
        return best_view, best_val, best_sim

    # -- a scene ------------------------------------------------------------------------------
    def recognize(self, objects: list[ObjectDescription], scene: SceneContext | None = None) -> list[Detection]:
        """One ``Detection`` per object (``index`` = position in ``objects``); ``scene.depth``: the
        scene's depth image for occlusion-aware verification (organised frames)."""
        depth: SceneDepth | None = None if scene is None else scene.depth
        m = self.models
        per_obj = []
        for obj in objects:
            t0 = time.perf_counter()
            cands, ms = self.hypotheses(obj)
            ms["total"] = (time.perf_counter() - t0) * 1e3
            per_obj.append((cands, ms))
        # Verification: the best refined hypothesis of each distinct object name per cluster.
        posed, owner = [], []
        for i, (cands, _) in enumerate(per_obj):
            seen = set()
            for c in cands:
                if c.direct or c.fit is None or c.fit.score < self.cfg.min_fit or m.names[c.view] in seen:
                    continue
                seen.add(m.names[c.view])
                posed.append(PosedHypothesis(m.cloud(c.view), m.normals(c.view), c.fit.pose))
                owner.append((i, c))
                if len(seen) >= 3:
                    break
        active = np.ones(len(posed), bool)
        if self.cfg.verify and posed:
            t0 = time.perf_counter()
            cloud = np.concatenate([o.cloud for o in objects])
            normals = np.concatenate([o.cloud_normals for o in objects])
            active = verify(posed, cloud, normals, self.cfg.verification, depth,
                            inlier_distance=self.cfg.inlier_distance)
            dt = (time.perf_counter() - t0) * 1e3
            for _, ms in per_obj:
                ms["verify"] = dt / max(len(objects), 1)
        dets = []
        for i, (obj, (cands, ms)) in enumerate(zip(objects, per_obj)):
            hyps = [Hypothesis(name=str(m.names[c.view]), category=str(m.categories[c.view]),
                               color=str(m.colors[c.view]), view_id=c.view, distance=c.distance,
                               score=None if c.fit is None else c.fit.score,
                               pose=None if c.fit is None else c.fit.pose) for c in cands]
            # Verification decides whether the object is explained at all; naming then weighs every
            # geometrically plausible category (verification keeps one hypothesis per cluster, and
            # between similar shapes that choice is better left to colour).
            verified = any(a for (j, _), a in zip(owner, active) if j == i)
            survivors = [c for j, c in owner if j == i] if verified else []
            if cands and cands[0].direct:
                survivors = cands[:1]
            best_dist = min((c.distance for c in cands), default=float("inf"))
            det = Detection(index=i, name=UNKNOWN, distance=best_dist, centroid=obj.centroid,
                            size=obj.size, hypotheses=hyps, ms=ms)
            if survivors and min(c.distance for c in survivors) <= self.reject:
                view, score, sim = self._colour_name(obj, survivors)
                geo_best = max(survivors, key=lambda c: c.fit.score if c.fit is not None else 0.0)
                det.confidence = float(np.clip(score, 0.0, 1.0))
                # The shape is verified: its category stands even when no instance is close enough
                # in colour (a can of an unknown brand is still a can).
                det.category = str(m.categories[geo_best.view])
                det.pose = None if geo_best.fit is None else geo_best.fit.pose
                if det.confidence >= self.unknown_confidence or survivors[0].direct:
                    det.name, det.category = str(m.names[view]), str(m.categories[view])
                    det.color = str(m.colors[view])
                    same = [c for c in survivors if m.names[c.view] == m.names[view]]
                    pose_from = same[0] if same else geo_best
                    det.distance = pose_from.distance
                    det.pose = None if pose_from.fit is None else pose_from.fit.pose
            dets.append(det)
        return dets


register(Method(
    name="vfh", pipeline=VfhPipeline, config=VfhConfig, table="vfh",
    descriptors=("vfh", "vfh_pcl", "crh", "hs_hist"), calibrate=calibrate_vfh,
    summary="VFH chi-square kNN, CRH roll, ICP, size constraint, global hypothesis verification, "
            "H-S colour within the category; 6-DoF pose (Aldoma, Rusu et al.)"))
