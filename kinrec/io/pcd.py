"""PCD files (ascii, binary, binary_compressed) via pypcd4, to and from ``Frame``.

A first version: the io issue hardens header validation and error messages.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pypcd4 import PointCloud

from kinrec.errors import InputError
from kinrec.frame import Frame


def _unpack_rgb(col: np.ndarray) -> np.ndarray:
    """Packed PCL colour (float32 bits or uint32, 0x00RRGGBB / 0xAARRGGBB) -> (N, 3) uint8 RGB."""
    u = np.ascontiguousarray(col).view(np.uint32) if col.dtype == np.float32 else col.astype(np.uint32)
    return np.stack([(u >> 16) & 255, (u >> 8) & 255, u & 255], axis=1).astype(np.uint8)


def read_pcd(path: str | Path, *, drop_nan: bool = False) -> Frame:
    """Read a PCD file into a ``Frame`` (organised when HEIGHT > 1)."""
    path = Path(path)
    try:
        pc = PointCloud.from_path(path)
    except FileNotFoundError:
        raise InputError("file not found", path) from None
    except Exception as exc:  # pypcd4 raises assorted errors on malformed files
        raise InputError(f"not a readable PCD file ({exc})", path) from None
    data = pc.pc_data
    names = data.dtype.names or ()
    if not {"x", "y", "z"} <= set(names):
        raise InputError(f"PCD has no x y z fields (fields: {' '.join(names)})", path)
    pts = np.stack([data["x"], data["y"], data["z"]], axis=1).astype(np.float32)
    colors = None
    for name in ("rgb", "rgba"):
        if name in names:
            colors = _unpack_rgb(data[name])
            break
    normals = None
    if {"normal_x", "normal_y", "normal_z"} <= set(names):
        normals = np.stack([data["normal_x"], data["normal_y"], data["normal_z"]], axis=1)
    labels = data["label"].astype(np.int32) if "label" in names else None
    pixels = None
    if {"u", "v"} <= set(names):
        pixels = np.stack([data["u"], data["v"]], axis=1).astype(np.int32)
    h, w = int(pc.metadata.height), int(pc.metadata.width)
    frame = Frame(points=pts, colors=colors, shape=(h, w) if h > 1 else None, labels=labels,
                  normals=normals, pixels=pixels, source=path)
    if frame.is_organized:
        from kinrec.frame import Intrinsics

        frame.intrinsics = Intrinsics().scaled(w, h) if (w, h) != (640, 480) else Intrinsics()
    return frame.dropna() if drop_nan else frame
