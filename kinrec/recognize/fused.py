"""The ``fused`` pipeline: every descriptor the database holds, combined into one calibrated
probability per candidate name (``kinrec.recognize.combiner``) — per segmented object

    VFH / FPFH+hue chi-square, the four H-S histogram comparisons, Hough- and colour-spectrum
    fitness, the VFH nearest views' vote and the size against each model
    -> learned combiner (boosted trees, cross-fitted Platt calibration) -> P(name) for each
       candidate, P(unknown)
    -> the most probable name if its probability reaches ``min_confidence`` (calibrated)
    -> its pose by CRH roll + ICP on the name's nearest VFH view (Aldoma, Rusu et al.).

``confidence`` is that probability (the evaluate report checks its calibration: reliability diagram
and expected calibration error). The combiner is fitted at ``kinrec train`` from the database
itself (leave-one-scene-out) and stored in its ``/stats``; a database trained before it existed is
fitted when the pipeline is built, with a note (``FusedPipeline.note``).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np
import open3d as o3d

from kinrec.db.views import ModelViews
from kinrec.recognize.alignment import coarse_poses, icp, score_fit, subsample
from kinrec.recognize.combiner import CHANNELS, Combiner, EvidenceModel, fit_combiner
from kinrec.recognize.config import DescribeConfig, VfhConfig
from kinrec.recognize.description import ObjectDescription
from kinrec.recognize.detection import UNKNOWN, Detection, Hypothesis
from kinrec.recognize.registry import Method, SceneContext, register

STATS_KEY = "fused_combiner"
"""The combiner's key in the database's ``/stats``."""


@dataclass(frozen=True)
class FusedConfig:
    """The ``fused`` pipeline. TOML: ``[fused]``."""

    min_confidence: float | None = None
    """The single accept knob: an object is named when its most probable name has at least this
    probability, else ``unknown``. None: the database's (``Combiner.accept``, the probability that
    maximises identity F1 over its own leave-one-scene-out queries)."""
    k: int = 5
    """Hypotheses (distinct names with their probabilities) reported, best first."""
    pose: bool = True
    """Estimate the named object's 6-DoF pose (CRH roll + ICP, as ``vfh``; about 5 ms an object)."""


def calibrate_fused(models: ModelViews) -> dict:
    """``Method.calibrate``: the combiner learned from ``models``, stored under ``fused_combiner``.

    Nothing when the views carry no sizes or scenes (a model set rebuilt from descriptors alone, as
    ``kinrec train --append`` calibrates): the pipeline then fits from the loaded database."""
    if not len(models.names) or not np.asarray(models.sizes).any():
        return {}
    combiner = fit_combiner(models)
    return {} if combiner is None else {STATS_KEY: combiner.to_stats()}


class FusedPipeline:
    """Name each object by the combiner's most probable candidate (see the module docstring)."""

    def __init__(self, models: ModelViews, config: FusedConfig | None = None,
                 describe: DescribeConfig | None = None) -> None:
        self.models = models
        self.cfg = config or FusedConfig()
        self.note = ""
        combiner = Combiner.from_stats(models.stats.get(STATS_KEY, {}))
        usable = combiner is not None and all(CHANNELS[c] in models.descriptors for c in combiner.channels)
        if not usable:
            self.note = ("the database holds no fused combiner of this kinrec (trained by an older "
                         "version): fitted from its views now; re-train to store one")
            warnings.warn(self.note, stacklevel=2)
            combiner = fit_combiner(models)
        self.combiner = combiner
        self.evidence = EvidenceModel(models, combiner.channels if combiner is not None else None)
        self.pose_cfg = VfhConfig()
        self.min_confidence = self.cfg.min_confidence if self.cfg.min_confidence is not None else (
            combiner.accept if combiner is not None else 0.5)

    @property
    def channels(self) -> tuple[str, ...]:
        """The evidence channels in use (what the database holds)."""
        return self.evidence.channels

    def _pose(self, obj: ObjectDescription, view: int) -> np.ndarray | None:
        """CRH roll + ICP of database ``view`` onto the object (the ``vfh`` pipeline's alignment)."""
        m, cfg = self.models, self.pose_cfg
        if "crh" not in m.descriptors or "crh" not in obj.descriptors or not len(obj.cloud):
            return None
        sample = subsample(m.cloud(view), cfg.icp_points)
        if not len(sample):
            return None
        rolls = coarse_poses(sample, m.centroids[view], m.descriptors["crh"][view], obj.centroid,
                             obj.descriptors["crh"], obj.tree, n_rolls=cfg.roll_candidates, eps=cfg.inlier_distance)
        scene_pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(obj.cloud.astype(np.float64)))
        pose = icp(sample, scene_pcd, rolls[0][1], max_correspondence=cfg.icp_max_correspondence,
                   iterations=cfg.icp_iterations)
        return score_fit(pose, m.cloud(view), obj.cloud, obj.tree, cfg.inlier_distance).pose

    def recognize(self, objects: list[ObjectDescription], scene: SceneContext | None = None) -> list[Detection]:
        m = self.models
        dets: list[Detection] = []
        for i, obj in enumerate(objects):
            t0 = time.perf_counter()
            det = Detection(index=i, name=UNKNOWN, centroid=obj.centroid, size=obj.size)
            if self.combiner is None:
                det.ms = {"fused": (time.perf_counter() - t0) * 1e3}
                dets.append(det)
                continue
            scores = self.evidence.scores(obj.descriptors)
            ev = self.evidence.evidence(obj.descriptors, obj.size, scores=scores)
            p, _unknown = self.combiner.name_probabilities(ev.features)
            order = np.argsort(-p, kind="stable")
            t1 = time.perf_counter()
            det.hypotheses = [
                Hypothesis(name=str(ev.names[j]), category=str(m.categories[ev.views[j]]),
                           color=str(m.colors[ev.views[j]]), view_id=int(ev.views[j]),
                           distance=float(np.expm1(scores["vfh"][ev.views[j]])) if "vfh" in scores else float("nan"),
                           score=float(p[j])) for j in order[:max(self.cfg.k, 1)]]
            if len(order):
                best = det.hypotheses[0]
                det.confidence = float(p[order[0]])
                det.distance = best.distance
                if det.confidence >= self.min_confidence:
                    det.accept(best)
                    if self.cfg.pose:
                        det.pose = best.pose = self._pose(obj, best.view_id)
            t2 = time.perf_counter()
            det.ms = {"fused": (t1 - t0) * 1e3, "pose": (t2 - t1) * 1e3}
            dets.append(det)
        return dets


register(Method(
    name="fused", pipeline=FusedPipeline, config=FusedConfig, table="fused",
    descriptors=("vfh", "hs_hist"), calibrate=calibrate_fused, uses_every_descriptor=True,
    summary="every descriptor the database holds (VFH, FPFH+hue, H-S histograms, Hough and colour "
            "spectra, size) in one learned, calibrated probability per name, P(unknown); 6-DoF pose"))
