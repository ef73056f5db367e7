"""The Washington RGB-D Object Dataset's cropped views (Lai, Bo, Ren, Fox, ICRA 2011).

Each view is four files sharing a stem, e.g. ``apple_1_1_1``::

    apple_1_1_1_crop.png       colour crop (8-bit RGB)
    apple_1_1_1_depthcrop.png  depth crop (16-bit, millimetres, 0 = no reading)
    apple_1_1_1_maskcrop.png   object mask (non-zero = object)
    apple_1_1_1_loc.txt        "x,y": the crop's top-left pixel in the 640x480 image, 1-based

They are back-projected as the dataset's own ``depthToCloud.m`` (Liefeng Bo and Kevin Lai) does:
centre (320, 240) and focal constant 570.3 in MATLAB's 1-based pixel coordinates, so the crop pixel
at 0-based column i, row j becomes x = (i + left - 320) z / 570.3, y = (j + top - 240) z / 570.3,
z = depth / 1000 m. In kinrec's 0-based full-image coordinates (u = i + left - 1) that is fx = fy =
570.3, cx = 319, cy = 239 (``WASHINGTON_INTRINSICS``). Only masked pixels with a depth reading are
kept.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from kinrec.errors import InputError
from kinrec.frame import Frame, Intrinsics
from kinrec.io.rgbd import DEFAULT_DEPTH_SCALE, read_color_png, read_depth_png

WASHINGTON_FOCAL = 570.3
WASHINGTON_CENTER = (320, 240)  # 1-based (MATLAB) pixel coordinates, as in depthToCloud.m
WASHINGTON_INTRINSICS = Intrinsics(WASHINGTON_FOCAL, WASHINGTON_FOCAL, WASHINGTON_CENTER[0] - 1.0,
                                   WASHINGTON_CENTER[1] - 1.0, 640, 480)
_SUFFIXES = {"crop": "_crop.png", "depthcrop": "_depthcrop.png", "maskcrop": "_maskcrop.png",
             "loc": "_loc.txt"}


@dataclass(frozen=True)
class WashingtonFiles:
    """The four files of one cropped view."""

    crop: Path
    depthcrop: Path
    maskcrop: Path
    loc: Path
    stem: str


def washington_stem(path: str | Path) -> str | None:
    """The view's stem when ``path`` is one of its four files (by name), else None."""
    name = Path(path).name
    for suffix in _SUFFIXES.values():
        if name.endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)]
    return None


def is_washington_file(path: str | Path) -> bool:
    return washington_stem(path) is not None


def find_washington_files(path: str | Path) -> WashingtonFiles:
    """The four files of the view ``path`` (any of them) belongs to; ``InputError`` if one is missing."""
    path = Path(path)
    stem = washington_stem(path)
    if stem is None:
        raise InputError("not a Washington RGB-D crop file (*_crop.png, *_depthcrop.png, *_maskcrop.png, "
                         "*_loc.txt)", path)
    files = {key: path.parent / f"{stem}{suffix}" for key, suffix in _SUFFIXES.items()}
    for key, file in files.items():
        if not file.is_file():
            raise InputError(f"Washington RGB-D view {stem} has no {file.name} ({key} file missing)", path)
    return WashingtonFiles(stem=stem, **files)


def read_loc(path: str | Path) -> tuple[int, int]:
    """(left, top): the crop's top-left pixel in the full image, 1-based, from a ``*_loc.txt``."""
    path = Path(path)
    try:
        text = path.read_text(encoding="ascii", errors="replace")
    except OSError as exc:
        raise InputError(f"cannot read crop location ({exc.strerror or exc})", path) from None
    tokens = [t for t in re.split(r"[,\s]+", text.strip()) if t]
    try:
        left, top = (int(float(t)) for t in tokens[:2])
        if len(tokens) < 2:
            raise ValueError
    except ValueError:
        raise InputError(f"crop location must be 'x,y' (two integers), got {text.strip()[:40]!r}",
                         path) from None
    if left < 1 or top < 1:
        raise InputError(f"crop location ({left}, {top}) is not a 1-based pixel position", path)
    return left, top


def crop_to_points(depth_mm: np.ndarray, left: int, top: int, depth_scale: float = DEFAULT_DEPTH_SCALE
                   ) -> np.ndarray:
    """Back-project a depth crop as ``depthToCloud.m`` (float64 arithmetic, as MATLAB).

    Parameters
    ----------
    depth_mm : (h, w) array of uint16
        Depth units (0 = no reading).
    left, top : int
        1-based crop origin from ``_loc.txt``.
    depth_scale : float
        Metres per depth unit.

    Returns
    -------
    (h*w, 3) array of float32
        Row-major points, NaN rows where the depth is 0.
    """
    z = depth_mm.astype(np.float64) * depth_scale
    return WASHINGTON_INTRINSICS.backproject(z, origin=(left - 1, top - 1), dtype=np.float64)


def read_washington(path: str | Path, *, depth_scale: float | None = None) -> Frame:
    """Read one Washington RGB-D Object view (given any of its four files) as an unorganised ``Frame``.

    Keeps the masked pixels with a depth reading, in row-major crop order; ``pixels`` holds their
    0-based (u, v) in the full 640x480 image, ``intrinsics`` is ``WASHINGTON_INTRINSICS`` and
    ``meta`` has ``crop_origin`` (1-based left, top) and ``crop_shape``.

    depth_scale: metres per depth unit (default 0.001, the dataset's millimetres).
    Raises ``InputError`` naming the file for a missing file, 8-bit/multi-channel depth, crops of
    different sizes, a malformed ``_loc.txt`` or no masked pixel with depth.
    """
    files = find_washington_files(path)
    depth = read_depth_png(files.depthcrop)
    color = read_color_png(files.crop)
    mask = cv2.imread(str(files.maskcrop), cv2.IMREAD_GRAYSCALE)
    if mask is None:
        raise InputError("not a readable image", files.maskcrop)
    for other, image in ((files.crop, color), (files.maskcrop, mask)):
        if image.shape[:2] != depth.shape:
            raise InputError(f"{other.name} is {image.shape[1]}x{image.shape[0]} but the depth crop is "
                             f"{depth.shape[1]}x{depth.shape[0]}", other)
    left, top = read_loc(files.loc)
    scale = DEFAULT_DEPTH_SCALE if depth_scale is None else depth_scale
    if not scale > 0:
        raise ValueError(f"depth_scale must be positive, got {scale}")
    keep = ((mask.reshape(-1) > 0) & (depth.reshape(-1) > 0))
    if not keep.any():
        raise InputError("no masked pixel has a depth reading", files.maskcrop)
    idx = np.flatnonzero(keep)
    h, w = depth.shape
    points = crop_to_points(depth, left, top, scale)[idx]
    pixels = np.stack([idx % w + left - 1, idx // w + top - 1], axis=1).astype(np.int32)
    return Frame(points=points, colors=color.reshape(-1, 3)[idx], intrinsics=WASHINGTON_INTRINSICS,
                 pixels=pixels, source=files.crop,
                 meta={"crop_origin": (left, top), "crop_shape": (h, w), "depth_scale": scale,
                       "washington_stem": files.stem})
