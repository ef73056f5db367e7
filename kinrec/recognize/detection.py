"""The one result type every recognition pipeline returns."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

UNKNOWN = "unknown"


@dataclass
class Hypothesis:
    """One candidate model view for an object (a kNN neighbour, possibly refined by ICP)."""

    name: str
    category: str
    color: str
    view_id: int
    distance: float  # descriptor distance (chi-square for VFH / FPFH+hue)
    score: float | None = None  # later-stage score (e.g. ICP inlier fraction both ways), higher = better
    pose: np.ndarray | None = None  # (4, 4) model view -> camera frame

    def to_json(self) -> dict:
        return {
            "name": self.name, "category": self.category, "color": self.color,
            "view_id": int(self.view_id), "distance": float(self.distance),
            "score": None if self.score is None else float(self.score),
            "pose": None if self.pose is None else np.asarray(self.pose).tolist(),
        }


@dataclass
class Detection:
    """A named (or ``unknown``) object in a scene.

    Attributes:
        index: the object's index in the scene's segmentation (None: the scene had no object).
        name: instance name, or ``unknown`` when rejected.
        category: geometric class (e.g. ``soda_can``); may be known when the instance is not.
        color: colour class (e.g. ``cola``), or "".
        distance: descriptor distance of the best hypothesis.
        confidence: in [0, 1], higher = more certain (used for ROC/AUC).
        pose: (4, 4) float64 model -> camera transform (``vfh`` pipeline), else None.
        centroid, size: of the segmented object (m).
        hypotheses: the candidates considered, best first.
        indices: (K,) point indices in the frame; mask: (H, W) bool, for organised frames.
        ms: per-stage timings (ms).
    """

    index: int | None
    name: str
    category: str = ""
    color: str = ""
    distance: float = float("inf")
    confidence: float = 0.0
    pose: np.ndarray | None = None
    centroid: np.ndarray | None = None
    size: np.ndarray | None = None
    hypotheses: list[Hypothesis] = field(default_factory=list)
    indices: np.ndarray | None = None
    mask: np.ndarray | None = None
    bbox: tuple[int, int, int, int] | None = None
    ms: dict[str, float] = field(default_factory=dict)

    @property
    def known(self) -> bool:
        return self.name != UNKNOWN

    def accept(self, hypothesis: Hypothesis) -> None:
        """Name the object after ``hypothesis`` (its instance, category and colour)."""
        self.name, self.category, self.color = hypothesis.name, hypothesis.category, hypothesis.color

    def to_json(self, scene: str) -> dict:
        """One JSON Lines record (the ``recognize --json`` format)."""
        vec = (lambda a: None if a is None else np.asarray(a, dtype=float).round(6).tolist())
        dist = float(self.distance)
        return {
            "scene": scene, "index": self.index, "name": self.name, "category": self.category,
            "color": self.color, "distance": dist if np.isfinite(dist) else None,
            "confidence": round(float(self.confidence), 6), "pose": vec(self.pose),
            "centroid": vec(self.centroid), "size": vec(self.size),
            "bbox": None if self.bbox is None else [int(b) for b in self.bbox],
            "hypotheses": [h.to_json() for h in self.hypotheses],
            "ms": {k: round(v, 3) for k, v in self.ms.items()},
        }
