"""The 2.5D Hough-spectrum pipeline (Mateo Sanguino & Ponce Gomez): the object's contour -> Hough
spectrum HS, its pixels -> colour spectrum CS; each database view scores the fused fitness
w = alpha w_CS + (1 - alpha) w_HS, the best view names the object unless w is below a threshold.

The database holds, per view, ``hough_spectrum`` (HS at the describe-time defaults: 5 degree step,
P = 100, 16 rho bins), ``hough_contour`` (200 contour points, so a config with another step, P or
rho resolution re-derives the views' spectra) and ``color_spectrum``. The threshold is calibrated
at training (``calibrate_hough``: the leave-one-view-out F1 maximum, as ``fpfh-hue``'s) unless the
config gives one. Output per object: name, w (``confidence``), w_HS, w_CS, the in-plane rotation
estimate (degrees, modulo 180) and the time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from kinrec.db.views import ModelViews
from kinrec.errors import InputError
from kinrec.features import HOUGH_POINTS as DEFAULT_POINTS
from kinrec.features import HOUGH_RHO_BINS as DEFAULT_RHO_BINS
from kinrec.features import HOUGH_STEP as DEFAULT_STEP
from kinrec.features import (
    color_fitness,
    color_spectrum,
    fused_fitness,
    hough_spectrum,
    mask_contour,
    sample_contour,
    spectrum_fitness,
)
from kinrec.recognize.config import DescribeConfig
from kinrec.recognize.description import DescriptorInput, ObjectDescription, register_descriptor
from kinrec.recognize.detection import UNKNOWN, Detection
from kinrec.recognize.image_object import ImageObject, described_image, image_object, top_hypotheses
from kinrec.recognize.registry import Method, SceneContext, register
from kinrec.recognize.thresholds import calibration_queries, f1_threshold, nearest_other

STORED_CONTOUR_POINTS = 200
"""Contour points kept per view (``hough_contour``): enough to re-sample any P <= 200."""


@dataclass(frozen=True)
class HoughConfig:
    """The ``hough`` pipeline (Mateo Sanguino & Ponce Gomez). TOML: ``[hough]``."""

    near: float | None = None
    """Distance window [near, far] (m): only the object's pixels with depth inside it form its mask,
    as the paper cuts the object out of the depth image. None: the segmentation's whole object."""
    far: float | None = None
    """Far end of the distance window (m); None: no far limit."""
    step: float = DEFAULT_STEP
    """Theta step Delta psi (degrees, a divisor of 180 in 1-10): the paper found 5-10 the best
    time/fitness trade-off."""
    points: int = DEFAULT_POINTS
    """Contour points P sampled evenly (0: all of them); the paper: 50-100."""
    rho_bins: int = DEFAULT_RHO_BINS
    """rho bins per half-extent of the contour (scale-free bins; 16 named most mosd/learn objects)."""
    alpha: float = 0.5
    """Weight of the colour spectrum in w = alpha w_CS + (1 - alpha) w_HS (the paper's option; 0.5
    beat 0 and 1 on mosd/learn, bench_hough2d)."""
    threshold: float | None = None
    """Fused fitness below which an object is unknown (the paper discarded w <= 0.6). None: the
    database's calibrated ``hough_threshold`` (computed for the default alpha; another alpha is
    re-calibrated on the database when the pipeline is built)."""
    k: int = 5
    """Hypotheses (distinct objects) reported, best first."""


@dataclass
class HoughDetection(Detection):
    """A ``Detection`` with the Hough pipeline's figures (``confidence`` is w, clipped to [0, 1])."""

    w: float = float("nan")
    w_hs: float = float("nan")
    w_cs: float = float("nan")
    rotation_deg: float = float("nan")
    extra: dict[str, float] = field(default_factory=dict)

    def to_json(self, scene: str) -> dict:
        out = super().to_json(scene)
        out.update({"w": _round(self.w), "w_hs": _round(self.w_hs), "w_cs": _round(self.w_cs),
                    "rotation_deg": _round(self.rotation_deg)})
        return out


def _round(x: float) -> float | None:
    return round(float(x), 6) if np.isfinite(x) else None


# ---------------------------------------------------------------------------------------------------
# Database descriptors


def _window(mask: np.ndarray, depth: np.ndarray | None, near: float | None, far: float | None) -> np.ndarray:
    if depth is None or (near is None and far is None):
        return mask
    keep = np.isfinite(depth)
    if near is not None:
        keep &= depth >= near
    if far is not None:
        keep &= depth <= far
    return mask & keep


def object_spectra(obj: ImageObject, *, step: float = DEFAULT_STEP, points: int = DEFAULT_POINTS,
                   rho_bins: int = DEFAULT_RHO_BINS, with_contour: bool = True
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(HS (180/step,) float32, CS float32, stored contour (2 * 200,) float32 or None when not
    ``with_contour``) of one object."""
    contour = mask_contour(obj.mask)
    hs = hough_spectrum(sample_contour(contour, points or "all"), step=step, rho_bins=rho_bins)
    cs = color_spectrum(np.zeros((0, 3), np.uint8) if obj.colors is None else obj.colors)
    if not with_contour:
        return hs, cs, None
    kept = np.zeros((STORED_CONTOUR_POINTS, 2), np.float32)
    sampled = sample_contour(contour, STORED_CONTOUR_POINTS)
    kept[:len(sampled)] = sampled
    if 0 < len(sampled) < STORED_CONTOUR_POINTS:
        kept[len(sampled):] = sampled[-1]  # repeat the last point: a short contour stays one shape
    return hs, cs, kept.ravel()


def _spectra(d: DescriptorInput) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``object_spectra`` of the described object, made once for its two stored keys."""
    if "hough" not in d.shared:
        d.shared["hough"] = object_spectra(described_image(d))
    return d.shared["hough"]


def _hs_descriptor(d: DescriptorInput) -> np.ndarray:
    return _spectra(d)[0]


def _cs_descriptor(d: DescriptorInput) -> np.ndarray:
    return color_spectrum(np.zeros((0, 3), np.uint8) if d.colors is None else d.colors)


def _contour_descriptor(d: DescriptorInput) -> np.ndarray:
    return _spectra(d)[2]


register_descriptor("hough_spectrum", _hs_descriptor)
register_descriptor("hough_contour", _contour_descriptor)
register_descriptor("color_spectrum", _cs_descriptor)


def view_spectra(models: ModelViews, cfg: HoughConfig) -> np.ndarray:
    """(V, 180/step) HS of every database view under ``cfg`` (the stored ones at the defaults)."""
    if (cfg.step, cfg.points, cfg.rho_bins) == (DEFAULT_STEP, DEFAULT_POINTS, DEFAULT_RHO_BINS):
        return np.asarray(models.descriptors["hough_spectrum"], np.float64)
    contours = np.asarray(models.descriptors["hough_contour"], np.float64).reshape(len(models), -1, 2)
    return np.stack([hough_spectrum(sample_contour(c, cfg.points or "all"), step=cfg.step, rho_bins=cfg.rho_bins)
                     for c in contours]).astype(np.float64)


def best_other_fitness(hs: np.ndarray, cs: np.ndarray, alpha: float, step: float,
                       queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each query view's best *other* view by fused fitness: (Q,) int64 rows and (Q,) their w
    (``nearest_other`` of -w). hs: (V, 180/step) Hough spectra; cs: (V, B) colour spectra; queries:
    (Q,) rows."""
    best, neg_w = nearest_other(
        lambda i: -fused_fitness(color_fitness(cs[i], cs), spectrum_fitness(hs[i], hs, step=step)[0], alpha), queries)
    return best, -neg_w


def hough_threshold(hs: np.ndarray, cs: np.ndarray, names: np.ndarray, alpha: float,
                    step: float = DEFAULT_STEP) -> float:
    """Fused-fitness threshold: the F1 maximum of naming each view by its best other view (the query
    views of ``calibration_queries``: every view up to ``CALIBRATION_QUERY_VIEWS``)."""
    if len(names) < 2:
        return float("-inf")
    names = np.asarray(names)
    queries = calibration_queries(names)
    best, w = best_other_fitness(hs, cs, alpha, step, queries)
    t = f1_threshold(-w, names[best] == names[queries])
    return -t if np.isfinite(t) else float("-inf")


def calibrate_hough(models: ModelViews) -> dict:
    """``hough_threshold`` (default alpha) for the database's ``/stats``."""
    hs = np.asarray(models.descriptors["hough_spectrum"], np.float64)
    cs = np.asarray(models.descriptors["color_spectrum"], np.float64)
    return {"hough_threshold": hough_threshold(hs, cs, models.names, HoughConfig().alpha)}


# ---------------------------------------------------------------------------------------------------
# The pipeline


def scene_image_object(obj: ObjectDescription, scene: SceneContext | None) -> ImageObject:
    """The query object's image form from the scene frame (full resolution), else its description."""
    if scene is not None and obj.object is not None:
        return image_object(scene.frame, obj.object.indices)
    return described_image(DescriptorInput(points=obj.points, normals=obj.normals, colors=obj.colors,
                                           config=DescribeConfig()))


class HoughPipeline:
    """Name each object by the database view of highest fused fitness w."""

    def __init__(self, models: ModelViews, config: HoughConfig | None = None,
                 describe: DescribeConfig | None = None) -> None:
        self.models = models
        self.cfg = cfg = config or HoughConfig()
        self.hs = view_spectra(models, cfg)
        self.cs = np.asarray(models.descriptors["color_spectrum"], np.float64)
        if cfg.threshold is not None:
            self.threshold = float(cfg.threshold)
        elif cfg.alpha == HoughConfig().alpha and (cfg.step, cfg.points, cfg.rho_bins) == (
                DEFAULT_STEP, DEFAULT_POINTS, DEFAULT_RHO_BINS) and "hough_threshold" in models.stats:
            self.threshold = float(models.stats["hough_threshold"])
        else:
            self.threshold = hough_threshold(self.hs, self.cs, models.names, cfg.alpha, cfg.step)

    def recognize(self, objects: list[ObjectDescription], scene: SceneContext | None = None) -> list[Detection]:
        cfg = self.cfg
        depth = None
        if scene is not None and scene.frame.shape is not None:
            depth = scene.frame.image(scene.frame.points[:, 2])
        dets: list[Detection] = []
        for i, obj in enumerate(objects):
            t0 = time.perf_counter()
            img = scene_image_object(obj, scene)
            if depth is not None and (cfg.near is not None or cfg.far is not None):
                img = ImageObject(mask=_window(img.mask, depth, cfg.near, cfg.far), colors=img.colors, gray=img.gray)
            t1 = time.perf_counter()
            hs, cs, _ = object_spectra(img, step=cfg.step, points=cfg.points, rho_bins=cfg.rho_bins,
                                       with_contour=False)
            t2 = time.perf_counter()
            w_hs, rot = spectrum_fitness(hs, self.hs, step=cfg.step)
            w_cs = color_fitness(cs, self.cs)
            w = fused_fitness(w_cs, w_hs, cfg.alpha)
            best = int(np.argmax(w))
            det = HoughDetection(index=i, name=UNKNOWN, distance=float(1.0 - w[best]),
                                 confidence=float(np.clip(w[best], 0.0, 1.0)), centroid=obj.centroid,
                                 size=obj.size, hypotheses=top_hypotheses(self.models, w, cfg.k),
                                 w=float(w[best]), w_hs=float(w_hs[best]), w_cs=float(w_cs[best]),
                                 rotation_deg=float(rot[best]))
            if w[best] >= self.threshold:
                v = best
                det.name, det.category, det.color = (str(self.models.names[v]), str(self.models.categories[v]),
                                                     str(self.models.colors[v]))
            t3 = time.perf_counter()
            det.ms = {"projection": (t1 - t0) * 1e3, "spectra": (t2 - t1) * 1e3,
                      "classification": (t3 - t2) * 1e3}
            dets.append(det)
        return dets


register(Method(
    name="hough", pipeline=HoughPipeline, config=HoughConfig, table="hough",
    descriptors=("hough_spectrum", "hough_contour", "color_spectrum"), calibrate=calibrate_hough,
    summary="2.5D Hough spectrum + colour spectrum, fused fitness w = a w_CS + (1 - a) w_HS "
            "(Mateo Sanguino & Ponce Gomez)"))


# ---------------------------------------------------------------------------------------------------
# ``kinrec describe VIEW --descriptor hough-spectrum|color-spectrum``


def view_image_object(frame, *, near: float | None = None, far: float | None = None) -> ImageObject:
    """The object of a view file in image form, as ``kinrec describe`` takes it.

    - organised frame with a distance window: the pixels whose depth lies in [near, far] (the
      paper's object mask from depth);
    - organised frame without one: the table-top segmentation's object nearest the camera (as
      training reduces a whole-scene view), or every finite point when no table is found;
    - unorganised view (a segmented PCD, a Washington crop with its mask): all its points.
    """
    if frame.shape is None:
        return image_object(frame)
    if near is not None or far is not None:
        z = frame.points[:, 2]
        keep = frame.finite_mask & (z >= (near if near is not None else -np.inf)) & (z <= (far if far is not None
                                                                                              else np.inf))
        return image_object(frame, np.flatnonzero(keep))
    from kinrec.segment import segment

    seg = segment(frame)
    if seg.objects:
        obj = min(seg.objects, key=lambda o: float(np.linalg.norm(o.centroid)))
        return image_object(frame, obj.indices)
    return image_object(frame)


def describe_spectrum(frame, descriptor: str, *, near: float | None = None, far: float | None = None,
                      step: float = DEFAULT_STEP, points: int = DEFAULT_POINTS,
                      rho_bins: int = DEFAULT_RHO_BINS) -> dict:
    """The Hough or colour spectrum of one view, as a JSON-able record.

    descriptor: "hough-spectrum" (HS, one value per theta bin) or "color-spectrum" (CS: hue |
    saturation | intensity). Returns {"descriptor", "n_pixels", "n_contour_points", "step",
    "points", "values"}.
    """
    if descriptor not in ("hough-spectrum", "color-spectrum"):
        raise InputError(f"descriptor must be hough-spectrum or color-spectrum, not {descriptor!r}", frame.source)
    img = view_image_object(frame, near=near, far=far)
    if not img.mask.any():
        raise InputError("no object pixels (empty view, or nothing inside the distance window)", frame.source)
    if descriptor == "color-spectrum" and (img.colors is None or not len(img.colors)):
        raise InputError("has no colour (rgb/rgba field), needed for color-spectrum", frame.source)
    hs, cs, _ = object_spectra(img, step=step, points=points, rho_bins=rho_bins, with_contour=False)
    values = hs if descriptor == "hough-spectrum" else cs
    return {"descriptor": descriptor, "n_pixels": int(img.mask.sum()),
            "n_contour_points": int(len(mask_contour(img.mask))), "step": float(step), "points": int(points),
            "values": [round(float(v), 6) for v in values]}
