"""Small synthetic RGB-D frames written to disk in any naming form, and table scenes with objects
(ray-cast by ``tests/segment/segment_synthetic.py``) with their instance labels."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import cv2
import numpy as np

from kinrec.frame import Intrinsics

H, W = 24, 32
CAM = Intrinsics(40.0, 42.0, 15.5, 11.5, W, H)  # fx != fy and off-centre: a swapped key shows


def images(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(depth uint16 mm in 0.6-1.2 m with some zeros, colour RGB uint8) of size H x W."""
    rng = np.random.default_rng(seed)
    depth = rng.integers(600, 1200, size=(H, W)).astype(np.uint16)
    depth[rng.random((H, W)) < 0.1] = 0
    color = rng.integers(0, 256, size=(H, W, 3), dtype=np.uint8)
    return depth, color


def expected_points(depth_m: np.ndarray, intr: Intrinsics = CAM) -> np.ndarray:
    """(H*W, 3) float64 back-projection, NaN where depth is 0 (the definition, written out)."""
    h, w = depth_m.shape
    z = np.where(depth_m > 0, depth_m, np.nan).astype(np.float64)
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    return np.stack([(u - intr.cx) * z / intr.fx, (v - intr.cy) * z / intr.fy, z], axis=-1).reshape(-1, 3)


def write_png(path: Path, image: np.ndarray) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    assert cv2.imwrite(str(path), image)
    return path


def write_pair(color_path: Path, depth_path: Path, depth: np.ndarray, color: np.ndarray) -> Path:
    write_png(color_path, color)
    write_png(depth_path, depth)
    return color_path


def write_json(path: Path, obj: object) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj))
    return path


def kinrec_camera(intr: Intrinsics = CAM, depth_scale: float = 0.001) -> dict:
    return {"fx": intr.fx, "fy": intr.fy, "cx": intr.cx, "cy": intr.cy, "depth_scale": depth_scale}


def _segment_synthetic():
    path = Path(__file__).resolve().parents[1] / "segment" / "segment_synthetic.py"
    spec = importlib.util.spec_from_file_location("segment_synthetic", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def table_scene(boxes: list, width: int = 320, height: int = 240
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, Intrinsics]:
    """A ray-cast table with boxes: (depth metres (H, W) float64, NaN none; colour (H, W, 3) uint8;
    labels (H, W) int: 0 none, 1 table, 2 + k box k; intrinsics)."""
    frame, label = _segment_synthetic().render(boxes, width=width, height=height)
    depth = frame.image(frame.points[:, 2]).astype(np.float64)
    return depth, frame.image(frame.colors), label.reshape(height, width), frame.intrinsics


def depth_units(depth_m: np.ndarray, scale: float) -> np.ndarray:
    """(H, W) uint16 depth in units of ``scale`` metres, 0 where there is no depth."""
    units = np.zeros(depth_m.shape, dtype=np.uint16)
    ok = np.isfinite(depth_m)
    units[ok] = np.rint(depth_m[ok] / scale).astype(np.uint16)
    return units
