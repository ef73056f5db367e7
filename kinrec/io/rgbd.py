"""RGB + 16-bit depth PNG pairs to and from ``Frame``.

A pair is found from either of its files by the names of ``kinrec.io.naming.PAIR_PATTERNS``
(``<stem>_rgb.png`` + ``<stem>_depth.png`` as kinrec writes them, ``<stem>-color.png``,
``<stem>.color.png``, ``color.png`` + ``depth.png``, ``<stem>.png`` + ``<stem>_depth.png``, ``rgb/`` +
``depth/`` folders). Depth is a single-channel 16-bit PNG, 0 = no reading, ``depth_scale`` metres per
unit (default 0.001: millimetres, as OpenNI writes; ``kinrec.io.depth_check`` warns when the depth
looks like another unit). Intrinsics come from a camera file of any form ``kinrec.io.camera`` reads,
searched beside the images and up the dataset's folders; kinrec's own form is::

    {"fx": 525.0, "fy": 525.0, "cx": 319.5, "cy": 239.5,        # or "K": [[fx,0,cx],[0,fy,cy],[0,0,1]]
     "width": 640, "height": 480,                              # optional: the size they are for
     "depth_scale": 0.001,                                     # optional: metres per depth unit
     "color": {"fx": ..., "fy": ..., "cx": ..., "cy": ...},    # optional: colour camera
     "depth_to_color": [[r, r, r, t], ..., [0, 0, 0, 1]]}      # optional: 4x4, metres

When ``depth_to_color`` is given the depth is registered to the colour camera by projecting each
depth point into it (nearest pixel, nearest point wins), so the frame lies on the colour image's
grid, in the colour camera's frame. Without a camera file square-pixel Kinect v1 defaults at the
image's size (``kinrec.io.camera.default_intrinsics``) are used and a ``DefaultIntrinsicsWarning``
(a Python ``warnings`` category, subclass of ``UserWarning``) says which.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from kinrec.errors import InputError
from kinrec.frame import Frame, Intrinsics
from kinrec.io import atomic, depth_check, masks, naming
from kinrec.io import camera as camera_module
from kinrec.io.camera import (  # noqa: F401 - DefaultIntrinsicsWarning re-exported where it lived
    CAMERA_FILE_NAMES,
    CameraParams,
    DefaultIntrinsicsWarning,
    read_camera_file,
)

DEFAULT_DEPTH_SCALE = 0.001  # metres per unit: OpenNI / Kinect millimetres


@dataclass(frozen=True)
class RgbdPair:
    """The two files of one RGB-D frame. ``stem`` names the frame (shared part of the names)."""

    color: Path
    depth: Path
    stem: str


@dataclass(frozen=True)
class RgbdFiles:
    """What ``write_rgbd`` wrote (``camera`` is None when no camera file was written)."""

    color: Path
    depth: Path
    camera: Path | None


# ----------------------------------------------------------------------------- finding pairs

def is_depth_image_name(path: str | Path) -> bool:
    """True for the depth half of a pair by its name (``kinrec.io.naming.PAIR_PATTERNS``, ``depth/*.png``)."""
    return naming.is_depth_name(path)


def find_rgbd_pair(path: str | Path) -> RgbdPair:
    """The colour and depth files of the pair ``path`` (either file) belongs to (``naming.match_pair``).

    Raises ``InputError`` naming ``path`` when it is not an image of a pair or its partner file is missing.
    """
    path = Path(path)
    if path.suffix.lower() not in (".png", ".jpg", ".jpeg"):
        raise InputError("not a PNG image (an RGB-D pair is two .png files)", path)
    if not path.is_file():
        raise InputError("file not found", path)
    color, depth, name = naming.match_pair(path)
    wanted = depth if path == color else color
    if not wanted.is_file():
        role = "depth" if wanted == depth else "colour"
        raise InputError(f"no {role} image for this RGB-D frame (looked for {wanted})", path)
    return RgbdPair(color=color, depth=depth, stem=name)


# ----------------------------------------------------------------------------- camera files

def find_camera_file(*folders: str | Path) -> Path | None:
    """The first of ``CAMERA_FILE_NAMES`` in the first folder that has one (``kinrec.io.camera``)."""
    for folder in dict.fromkeys(Path(f) for f in folders):
        for name in CAMERA_FILE_NAMES:
            if (folder / name).is_file():
                return folder / name
    return None


def _sized(intrinsics: Intrinsics, width: int, height: int) -> Intrinsics:
    """The intrinsics at the image's size: the file's own size is rescaled, an unstated one is set."""
    if intrinsics.width == 0 or intrinsics.height == 0:
        return replace(intrinsics, width=width, height=height)
    if (intrinsics.width, intrinsics.height) != (width, height):
        return intrinsics.scaled(width, height)
    return intrinsics


# ----------------------------------------------------------------------------- geometry

def depth_to_points(depth_m: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """Back-project a depth image through a pinhole camera (``Intrinsics.backproject``).

    Parameters
    ----------
    depth_m : (H, W) array of float
        Depth in metres, NaN (or 0) where there is no reading.
    intrinsics : Intrinsics
        The depth camera.

    Returns
    -------
    (H*W, 3) array of float32
        Row-major points (point v*W + u is pixel (u, v)), NaN rows where there is no reading:
        x = (u - cx) / fx z, y = (v - cy) / fy z, in float32 arithmetic.
    """
    return intrinsics.backproject(depth_m)


def register_depth(depth_m: np.ndarray, depth_intrinsics: Intrinsics, color_intrinsics: Intrinsics,
                   depth_to_color: np.ndarray, color_shape: tuple[int, int]) -> np.ndarray:
    """Re-project a depth image into the colour camera (OpenNI-style depth registration).

    depth_m: (H, W) float metres, NaN/0 = no reading. depth_to_color: (4, 4) rigid transform.
    color_shape: (Hc, Wc). Returns (Hc, Wc) float32 depth along the colour camera's z, NaN where no
    depth point lands; where several land on one pixel the nearest is kept (z-buffer).
    """
    points = depth_to_points(depth_m, depth_intrinsics)
    points = points[np.isfinite(points).all(axis=1)].astype(np.float64)
    t = np.asarray(depth_to_color, dtype=np.float64)
    moved = points @ t[:3, :3].T + t[:3, 3]
    moved = moved[moved[:, 2] > 0]
    hc, wc = color_shape
    out = np.full(hc * wc, np.nan, dtype=np.float32)
    if len(moved) == 0:
        return out.reshape(hc, wc)
    z = moved[:, 2]
    u, v = np.rint(color_intrinsics.project(moved)).astype(np.int64).T
    inside = (u >= 0) & (u < wc) & (v >= 0) & (v < hc)
    lin, z = v[inside] * wc + u[inside], z[inside]
    order = np.lexsort((z, lin))  # by pixel, then nearest first
    first_lin, first = np.unique(lin[order], return_index=True)
    out[first_lin] = z[order][first]
    return out.reshape(hc, wc)


# ----------------------------------------------------------------------------- reading

def read_depth_png(path: str | Path) -> np.ndarray:
    """(H, W) uint16 depth image; ``InputError`` unless the PNG is single-channel 16-bit."""
    path = Path(path)
    if not path.is_file():
        raise InputError("depth image not found", path)
    depth = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if depth is None:
        raise InputError("not a readable image", path)
    if depth.ndim == 3 and depth.shape[2] > 1:
        raise InputError(f"depth PNG has {depth.shape[2]} channels; need a single-channel 16-bit image "
                         "(depth units, 0 = no reading)", path)
    depth = depth.reshape(depth.shape[0], depth.shape[1])
    if depth.dtype != np.uint16:
        bits = depth.dtype.itemsize * 8
        raise InputError(f"depth PNG is {bits}-bit {depth.dtype.name}; need 16-bit depth (e.g. millimetres, "
                         "0 = no reading)", path)
    return depth


def read_color_png(path: str | Path) -> np.ndarray:
    """(H, W, 3) uint8 RGB image (8-bit; 16-bit colour is reduced by OpenCV, alpha dropped)."""
    path = Path(path)
    if not path.is_file():
        raise InputError("colour image not found", path)
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise InputError("not a readable image", path)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def camera_for(pair: RgbdPair) -> CameraParams | None:
    """The camera file of a pair, searched as ``kinrec.io.camera.find_camera_file`` does, or None."""
    hit = camera_module.find_camera_file(pair.color, pair.depth, pair.stem)
    return None if hit is None else read_camera_file(hit[0], frame_id=hit[1])


def read_rgbd(path: str | Path, *, depth_scale: float | None = None,
              camera: CameraParams | str | Path | None = None, drop_nan: bool = False,
              intrinsics: Intrinsics | str | None = None, strict: bool = False,
              root: str | Path | None = None) -> Frame:
    """Read an RGB-D pair (given either file) into an organised ``Frame``.

    Parameters
    ----------
    path
        the colour or the depth PNG of the pair.
    depth_scale
        metres per depth unit; overrides the camera file's (default 0.001).
    camera
        a ``CameraParams`` or a camera file (any form of ``kinrec.io.camera``) to use instead of
        looking for one beside the frame and up to ``root``.
    drop_nan
        return only pixels with a depth reading (unorganised, pixel order kept).
    intrinsics
        ``Intrinsics`` or ``"fx,fy,cx,cy"`` overriding any camera file's.
    strict
        a depth unit that looks wrong (``kinrec.io.depth_check``) is an ``InputError``, not a warning.
    root
        the dataset folder the camera-file search stops at.

    Returns an organised frame (``shape`` = image size) with NaN points where depth is 0, colours
    for every pixel, ``intrinsics`` the camera the points are in, ``source`` the colour file and
    ``meta`` with ``color_path``, ``depth_path``, ``depth_scale``, ``camera_file``, ``camera_form``,
    ``label_path``. ``labels`` are the frame's instance-label PNG (``kinrec.io.masks``) when it has one.

    Raises ``InputError`` naming the offending file for a missing partner, an 8-bit or multi-channel
    depth PNG, depth/colour size mismatch (without ``depth_to_color``), a malformed camera file or a
    depth image with no reading at all. Warns ``DefaultIntrinsicsWarning`` when no camera file exists.
    """
    pair = find_rgbd_pair(path)
    depth = read_depth_png(pair.depth)
    color = read_color_png(pair.color)
    h, w = depth.shape
    camera = camera_module.resolve_camera(pair.color, pair.depth, pair.stem, (w, h), camera=camera,
                                          intrinsics=intrinsics, root=root)
    scale = depth_scale if depth_scale is not None else (camera.depth_scale or DEFAULT_DEPTH_SCALE)
    if not scale > 0:
        raise ValueError(f"depth_scale must be positive, got {scale}")
    depth_check.check_depth_units(depth, scale, pair.depth, strict=strict)
    depth_intr = _sized(camera.depth, w, h)
    z = depth.astype(np.float32) * np.float32(scale)
    z[depth == 0] = np.nan
    if camera.depth_to_color is not None:
        hc, wc = color.shape[:2]
        color_intr = _sized(camera.color or camera.depth, wc, hc)
        z = register_depth(z, depth_intr, color_intr, camera.depth_to_color, (hc, wc))
        intrinsics = color_intr
    else:
        if color.shape[:2] != depth.shape:
            raise InputError(f"depth image is {w}x{h} but its colour image {pair.color.name} is "
                             f"{color.shape[1]}x{color.shape[0]} (give depth_to_color in camera.json to "
                             "register them)", pair.depth)
        intrinsics = depth_intr
    points = depth_to_points(z, intrinsics)
    if not np.isfinite(points[:, 2]).any():
        raise InputError("depth image has no reading (every pixel is 0)", pair.depth)
    label_path = masks.find_label_image(pair.color, pair.stem)
    labels = (masks.read_label_image(label_path, z.shape) if label_path is not None
              else masks.bop_label_image(pair.depth, pair.stem, z.shape))
    meta = {"color_path": pair.color, "depth_path": pair.depth, "depth_scale": scale,
            "camera_file": camera.source, "camera_form": camera.form, "label_path": label_path}
    frame = Frame(points=points, colors=color.reshape(-1, 3), shape=z.shape, intrinsics=intrinsics,
                  source=pair.color, meta=meta, labels=None if labels is None else labels.reshape(-1))
    return frame.dropna() if drop_nan else frame


# ----------------------------------------------------------------------------- writing

def write_file(path: Path, data: bytes) -> None:
    """Replace ``path`` with ``data`` atomically (``kinrec.io.atomic``; not fsync'ed, as ``write_pcd``:
    captures and renders write many files). Raises ``InputError`` naming the file (e.g. a full disk)."""
    try:
        atomic.write_bytes(path, data, durable=False)
    except OSError as exc:
        raise InputError(f"cannot write file ({exc.strerror or exc})", path) from None


def write_png(path: Path, image: np.ndarray, params: list[int] | None = None) -> Path:
    """Write an image as PNG atomically (``write_file``): (H, W, 3) uint8 in OpenCV's BGR order, or
    (H, W) uint8 / uint16; ``params``: OpenCV encoder flags. Returns ``path``."""
    ok, encoded = cv2.imencode(".png", image, params or [])
    if not ok:
        raise InputError("cannot encode PNG", path)
    write_file(path, encoded.tobytes())
    return path


def camera_json(intrinsics: Intrinsics, depth_scale: float) -> dict:
    """The ``camera.json`` object ``write_rgbd`` writes for these intrinsics."""
    return {"fx": intrinsics.fx, "fy": intrinsics.fy, "cx": intrinsics.cx, "cy": intrinsics.cy,
            "width": intrinsics.width, "height": intrinsics.height, "depth_scale": depth_scale}


def write_rgbd(stem_path: str | Path, frame: Frame, *, depth_scale: float = DEFAULT_DEPTH_SCALE,
               camera_file: bool = True) -> RgbdFiles:
    """Write an organised frame as ``<stem>_rgb.png`` + 16-bit ``<stem>_depth.png`` (+ ``camera.json``).

    Parameters
    ----------
    stem_path
        e.g. ``out/frame_0001`` -> ``out/frame_0001_rgb.png``, ``out/frame_0001_depth.png``.
    frame
        organised (``shape`` set), with ``colors``. Only each point's z is stored; ``read_rgbd``
        recomputes x, y from the intrinsics, so the frame should be a depth image's back-projection.
    depth_scale
        metres per depth unit (0.001 = millimetres). z is rounded to the nearest unit;
        NaN, z <= 0 and z beyond 65535 units are written as 0 (no reading).
    camera_file
        also write ``camera.json`` in the same folder (``frame.intrinsics``, or the Kinect
        v1 defaults at the frame's size, plus ``depth_scale``), replacing one already there.

    The files are written under temporary names and renamed, so a reader never sees a partial file.
    Returns the paths written. Raises ``ValueError`` for an unorganised or colourless frame,
    ``InputError`` when a file cannot be written.
    """
    if frame.shape is None:
        raise ValueError("write_rgbd needs an organised frame (frame.shape set)")
    if frame.colors is None:
        raise ValueError("write_rgbd needs a frame with colours")
    if not depth_scale > 0:
        raise ValueError(f"depth_scale must be positive, got {depth_scale}")
    stem_path = Path(stem_path)
    h, w = frame.shape
    color_path = stem_path.with_name(stem_path.name + "_rgb.png")
    depth_path = stem_path.with_name(stem_path.name + "_depth.png")

    z = frame.points[:, 2].astype(np.float64) / depth_scale
    valid = np.isfinite(z) & (z > 0)
    units = np.zeros(len(z), dtype=np.float64)
    units[valid] = np.rint(z[valid])
    units[units > np.iinfo(np.uint16).max] = 0
    depth_img = units.astype(np.uint16).reshape(h, w)
    bgr = cv2.cvtColor(frame.colors.reshape(h, w, 3), cv2.COLOR_RGB2BGR)
    for target, image in ((color_path, bgr), (depth_path, depth_img)):
        write_png(target, image)
    written_camera = None
    if camera_file:
        intrinsics = frame.intrinsics or Intrinsics().scaled(w, h)
        intrinsics = _sized(intrinsics, w, h)
        written_camera = stem_path.parent / CAMERA_FILE_NAMES[0]
        text = json.dumps(camera_json(intrinsics, depth_scale), indent=2) + "\n"
        write_file(written_camera, text.encode())
    return RgbdFiles(color=color_path, depth=depth_path, camera=written_camera)
