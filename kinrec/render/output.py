"""Writing renders to disk: PNGs, ``camera.json``, BOP-style pose files, organised PCDs with labels."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from kinrec.errors import InputError
from kinrec.frame import Frame, Intrinsics
from kinrec.io.rgbd import CAMERA_FILE_NAMES, DEFAULT_DEPTH_SCALE, camera_json, depth_to_points, write_file
from kinrec.io.rgbd import write_png as write_bgr_png


def _png_params(filter_name: str, strategy_name: str) -> list[int]:
    # libpng filter / zlib strategy (lossless whatever they are); OpenCV < 4.10 lacks the filter flag
    if not hasattr(cv2, "IMWRITE_PNG_FILTER"):
        return []
    return [cv2.IMWRITE_PNG_FILTER, getattr(cv2, filter_name), cv2.IMWRITE_PNG_STRATEGY, getattr(cv2, strategy_name)]


# Encoder settings per image kind, the fastest of libpng's filters x zlib's strategies on rendered
# 640 x 480 views (min of 12 encodes; same pixels decoded, sizes within 2 %): a noisy colour image
# compresses little, so Huffman coding after the Sub filter (11.8 ms, 347 KB; OpenCV's default 14.3 ms,
# 354 KB); a 0/255 mask is runs of equal bytes (0.7 ms against 1.1 ms). Depth keeps OpenCV's default
# (3.2 ms, 46 KB; unfiltered is faster but 50 % larger).
PNG_COLOR = _png_params("IMWRITE_PNG_FILTER_SUB", "IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY")
PNG_MASK = _png_params("IMWRITE_PNG_FILTER_NONE", "IMWRITE_PNG_STRATEGY_RLE")


def write_png(path: Path, image: np.ndarray, params: list[int] | None = None) -> None:
    """Write an image: (H, W, 3) uint8 RGB, (H, W) uint8 or uint16; params: OpenCV encoder flags."""
    write_bgr_png(path, cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3 else image, params)


def write_json(path: Path, obj: object) -> None:
    write_file(path, (json.dumps(obj, indent=1) + "\n").encode())


def depth_units(depth_m: np.ndarray, depth_scale: float = DEFAULT_DEPTH_SCALE) -> np.ndarray:
    """(H, W) uint16 depth image (0 = no reading) of metres, rounded to the nearest unit."""
    units = np.rint(np.asarray(depth_m, dtype=np.float64) / depth_scale)
    units[(units < 0) | (units > np.iinfo(np.uint16).max) | ~np.isfinite(units)] = 0
    return units.astype(np.uint16)


def write_rgbd_view(stem_path: Path, rgb: np.ndarray, depth_m: np.ndarray, mask: np.ndarray) -> None:
    """``<stem>_rgb.png``, 16-bit ``<stem>_depth.png`` (mm) and ``<stem>_mask.png``.

    mask: (H, W) bool (written 8-bit, 255 = object) or integer instance ids (written 16-bit).
    """
    write_png(stem_path.with_name(stem_path.name + "_rgb.png"), rgb, PNG_COLOR)
    write_png(stem_path.with_name(stem_path.name + "_depth.png"), depth_units(depth_m))
    m = np.asarray(mask)
    m = (m.astype(np.uint8) * 255) if m.dtype == bool else m.astype(np.uint16)
    write_png(stem_path.with_name(stem_path.name + "_mask.png"), m, PNG_MASK if m.dtype == np.uint8 else None)


def write_camera(folder: Path, intrinsics: Intrinsics, depth_scale: float = DEFAULT_DEPTH_SCALE) -> Path:
    """kinrec's ``camera.json`` (``kinrec.io.rgbd`` format) in ``folder``."""
    path = folder / CAMERA_FILE_NAMES[0]
    write_json(path, camera_json(intrinsics, depth_scale))
    return path


def bop_pose(cam_T_m2c: np.ndarray) -> dict:  # noqa: N803
    """A model -> camera pose as BOP writes it (``cam_R_m2c`` row-major 3x3, ``cam_t_m2c`` in mm)
    plus kinrec's 4 x 4 ``pose`` in metres."""
    t = np.asarray(cam_T_m2c, dtype=np.float64)
    return {"cam_R_m2c": [round(float(x), 9) for x in t[:3, :3].ravel()],
            "cam_t_m2c": [round(float(x) * 1000.0, 6) for x in t[:3, 3]],
            "pose": [[round(float(x), 9) for x in row] for row in t]}


def pose_from_bop(obj: dict) -> np.ndarray:
    """(4, 4) float64 model -> camera transform (metres) from ``cam_R_m2c`` / ``cam_t_m2c`` (mm)."""
    t = np.eye(4)
    t[:3, :3] = np.asarray(obj["cam_R_m2c"], dtype=np.float64).reshape(3, 3)
    t[:3, 3] = np.asarray(obj["cam_t_m2c"], dtype=np.float64) / 1000.0
    return t


def view_pose(source: str | Path) -> np.ndarray | None:
    """(4, 4) model -> camera pose of a rendered view from its ``<stem>_pose.json`` beside
    ``<stem>_rgb.png`` / ``_depth.png`` (``source``: any of the view's files), or None without one."""
    path = Path(source)
    stem = path.name.rsplit("_", 1)[0] if path.name.endswith((".png", ".json")) else path.name
    pose_file = path.with_name(f"{stem}_pose.json")
    if not pose_file.is_file():
        return None
    try:
        return pose_from_bop(json.loads(pose_file.read_text()))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"unreadable view pose ({exc})", pose_file) from None


def organised_frame(rgb: np.ndarray, depth_m: np.ndarray, intrinsics: Intrinsics,
                    labels: np.ndarray | None = None, source: str | None = None) -> Frame:
    """The organised ``Frame`` a depth + colour image pair back-projects to (NaN where depth is 0).

    Depth is first rounded to whole millimetres, so the frame equals what ``read_rgbd`` reads back
    from the written PNGs.
    """
    z = depth_units(depth_m).astype(np.float32) * np.float32(DEFAULT_DEPTH_SCALE)
    z[z == 0] = np.nan
    points = depth_to_points(z, intrinsics)
    return Frame(points=points, colors=rgb.reshape(-1, 3), shape=z.shape, intrinsics=intrinsics,
                 labels=None if labels is None else np.asarray(labels, dtype=np.int32).ravel(), source=source)
