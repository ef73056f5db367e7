"""Real image views for the 2D/2.5D descriptor tests: the milk carton of PCL's table-top scene
(``samples/``, always present) as an RGB image, a grey image and its pixel mask."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

SAMPLES = Path(__file__).resolve().parents[2] / "samples"


@dataclass(frozen=True)
class ImageView:
    rgb: np.ndarray    # (480, 640, 3) uint8
    gray: np.ndarray   # (480, 640) uint8
    mask: np.ndarray   # (480, 640) bool: the milk carton's pixels
    points: np.ndarray  # (N, 3) float32: the carton's points (PCL's segmented milk_color.pcd)
    grid: np.ndarray    # (480, 640, 3) float32: the scene's organised points (NaN: no reading)


@lru_cache(maxsize=1)
def milk_view() -> ImageView:
    """The milk carton: the pixels its points project to (the scene is back-projected with Kinect v1
    intrinsics, so each point lands within 1e-4 px of its own pixel; the test checks it)."""
    import cv2

    from kinrec.features._roi import pixels_mask
    from kinrec.frame import Intrinsics
    from kinrec.io.pcd import read_pcd

    scene = read_pcd(SAMPLES / "milk_cartoon_all_small_clorox.pcd")
    milk = read_pcd(SAMPLES / "train" / "milk" / "milk_color.pcd", drop_nan=True)
    rgb = scene.image(scene.colors)
    mask = pixels_mask(Intrinsics().project(milk.points), scene.shape)
    return ImageView(rgb, cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), mask, milk.points, scene.image(scene.points))


def rotate(image: np.ndarray, angle_deg: float, *, center: tuple[float, float] | None = None,
           scale: float = 1.0, nearest: bool = False) -> np.ndarray:
    """``image`` rotated counter-clockwise on screen by ``angle_deg`` (``cv2.getRotationMatrix2D``)."""
    import cv2

    h, w = image.shape[:2]
    c = center if center is not None else (w / 2, h / 2)
    m = cv2.getRotationMatrix2D(c, angle_deg, scale)
    flags = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
    src = image.astype(np.uint8) if image.dtype == bool else image
    out = cv2.warpAffine(src, m, (w, h), flags=flags)
    return out.astype(bool) if image.dtype == bool else out


def mask_center(mask: np.ndarray) -> tuple[float, float]:
    v, u = np.nonzero(mask)
    return float(u.mean()), float(v.mean())
