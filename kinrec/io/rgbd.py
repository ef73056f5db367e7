"""RGB + 16-bit depth PNG pairs to and from ``Frame``.

A pair is found from either of its files:

================================  ======================================  ==========================
colour                            depth                                   e.g.
================================  ======================================  ==========================
``<stem>_rgb.png``                ``<stem>_depth.png``                    kinrec's own ``write_rgbd``
``<stem>-color.png``              ``<stem>-depth.png``                    SceneNN / 7-Scenes style
``<stem>.png``                    ``<stem>_depth.png``                    Washington RGB-D Scenes
``rgb/<name>.png``                ``depth/<name>.png``                    folder layout
================================  ======================================  ==========================

Depth is a single-channel 16-bit PNG, 0 = no reading, ``depth_scale`` metres per unit (default
0.001: millimetres, as OpenNI writes). Intrinsics come from a camera file beside the images
(``camera.json``, ``camera_params.json`` or ``intrinsics.json``, in that order; for the folder
layout also the folder holding ``rgb/`` and ``depth/``)::

    {"fx": 525.0, "fy": 525.0, "cx": 319.5, "cy": 239.5,        # or "K": [[fx,0,cx],[0,fy,cy],[0,0,1]]
     "width": 640, "height": 480,                              # optional: the size they are for
     "depth_scale": 0.001,                                     # optional: metres per depth unit
     "color": {"fx": ..., "fy": ..., "cx": ..., "cy": ...},    # optional: colour camera
     "depth_to_color": [[r, r, r, t], ..., [0, 0, 0, 1]]}      # optional: 4x4, metres

When ``depth_to_color`` is given the depth is registered to the colour camera by projecting each
depth point into it (nearest pixel, nearest point wins), so the frame lies on the colour image's
grid, in the colour camera's frame. Without a camera file the Kinect v1 defaults (fx = fy = 525,
cx = 319.5, cy = 239.5, scaled to the image size) are used and a ``DefaultIntrinsicsWarning``
(a Python ``warnings`` category, subclass of ``UserWarning``) says so.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from kinrec.errors import InputError
from kinrec.frame import Frame, Intrinsics
from kinrec.io import atomic

CAMERA_FILE_NAMES = ("camera.json", "camera_params.json", "intrinsics.json")
DEFAULT_DEPTH_SCALE = 0.001  # metres per unit: OpenNI / Kinect millimetres


class DefaultIntrinsicsWarning(UserWarning):
    """No camera file was found beside an RGB-D pair; the Kinect v1 defaults were used."""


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


@dataclass(frozen=True)
class CameraParams:
    """A camera file's contents.

    Attributes:
        depth: intrinsics of the depth camera (width/height 0 when the file does not say).
        depth_scale: metres per depth unit, or None when the file does not say.
        color: intrinsics of the colour camera, or None (same as ``depth``).
        depth_to_color: (4, 4) float64 rigid transform from depth to colour camera, or None.
        source: the file read.
    """

    depth: Intrinsics
    depth_scale: float | None = None
    color: Intrinsics | None = None
    depth_to_color: np.ndarray | None = None
    source: Path | None = None


# ----------------------------------------------------------------------------- finding pairs

def _is_png(path: Path) -> bool:
    return path.suffix.lower() == ".png"


def _folder_partner(path: Path) -> Path | None:
    """For ``rgb/<name>`` the ``depth/<name>`` sibling and vice versa, when the other folder exists."""
    parent = path.parent
    other = {"rgb": "depth", "depth": "rgb"}.get(parent.name)
    if other is None or not (parent.parent / other).is_dir():
        return None
    return parent.parent / other / path.name


def is_depth_image_name(path: str | Path) -> bool:
    """True for the depth half of a pair by its name (``*_depth.png``, ``*-depth.png``, ``depth/*.png``)."""
    path = Path(path)
    if not _is_png(path):
        return False
    stem = path.stem
    if stem.endswith(("_depth", "-depth")):
        return True
    return path.parent.name == "depth" and (path.parent.parent / "rgb").is_dir()


def find_rgbd_pair(path: str | Path) -> RgbdPair:
    """The colour and depth files of the pair ``path`` (either file) belongs to.

    Raises ``InputError`` naming ``path`` when it is not a PNG or its partner file is missing.
    """
    path = Path(path)
    if not _is_png(path):
        raise InputError("not a PNG image (an RGB-D pair is two .png files)", path)
    if not path.is_file():
        raise InputError("file not found", path)
    d, stem = path.parent, path.stem
    suffix = path.suffix
    folder_partner = _folder_partner(path)
    if folder_partner is not None:
        color, depth = (path, folder_partner) if path.parent.name == "rgb" else (folder_partner, path)
        wanted, name = folder_partner, stem
    elif stem.endswith("_rgb"):
        name = stem[:-4]
        color, depth = path, d / f"{name}_depth{suffix}"
        wanted = depth
    elif stem.endswith("-color"):
        name = stem[:-6]
        color, depth = path, d / f"{name}-depth{suffix}"
        wanted = depth
    elif stem.endswith("-depth"):
        name = stem[:-6]
        color, depth = d / f"{name}-color{suffix}", path
        wanted = color
    elif stem.endswith("_depth"):
        name = stem[:-6]
        candidates = [d / f"{name}_rgb{suffix}", d / f"{name}{suffix}"]
        color = next((c for c in candidates if c.is_file()), candidates[0])
        depth, wanted = path, color
        if not color.is_file():
            raise InputError(f"no colour image for this depth image (looked for {candidates[0].name} "
                             f"and {candidates[1].name})", path)
    else:
        name = stem
        color, depth = path, d / f"{stem}_depth{suffix}"
        wanted = depth
    if not wanted.is_file():
        role = "depth" if wanted == depth else "colour"
        raise InputError(f"no {role} image for this RGB-D frame (looked for {wanted})", path)
    return RgbdPair(color=color, depth=depth, stem=name)


# ----------------------------------------------------------------------------- camera files

def _number(obj: dict, key: str, path: Path, where: str) -> float:
    value = obj.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"camera file: {where}{key} must be a finite number, got {value!r}", path)
    return float(value)


def _intrinsics_from(obj: dict, path: Path, where: str = "") -> Intrinsics:
    if "K" in obj:
        try:
            k = np.asarray(obj["K"], dtype=np.float64).reshape(3, 3)
        except (TypeError, ValueError):
            raise InputError(f"camera file: {where}K must be a 3x3 matrix", path) from None
        if not np.isfinite(k).all():
            raise InputError(f"camera file: {where}K has non-finite entries", path)
        fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
    elif all(key in obj for key in ("fx", "fy", "cx", "cy")):
        fx, fy, cx, cy = (_number(obj, key, path, where) for key in ("fx", "fy", "cx", "cy"))
    else:
        raise InputError(f"camera file: {where or 'top level '}needs fx, fy, cx, cy or a 3x3 K", path)
    if fx <= 0 or fy <= 0:
        raise InputError(f"camera file: {where}focal lengths must be positive (fx={fx}, fy={fy})", path)
    width = height = 0
    if "width" in obj or "height" in obj:
        width, height = (obj.get(key) for key in ("width", "height"))
        if not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in (width, height)):
            raise InputError(f"camera file: {where}width and height must be positive integers", path)
    return Intrinsics(float(fx), float(fy), float(cx), float(cy), width, height)


def read_camera_file(path: str | Path) -> CameraParams:
    """Read a ``camera.json`` / ``camera_params.json`` / ``intrinsics.json`` (format: module doc).

    Raises ``InputError`` naming the file when it is unreadable, not JSON or lacks the intrinsics.
    """
    path = Path(path)
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("camera file not found", path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read camera file ({exc})", path) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"camera file is not valid JSON ({exc.msg} at line {exc.lineno})", path) from None
    if not isinstance(obj, dict):
        raise InputError("camera file must hold a JSON object", path)
    if "K" not in obj and "fx" not in obj and isinstance(obj.get("depth"), dict):
        depth = _intrinsics_from(obj["depth"], path, "depth.")
    else:
        depth = _intrinsics_from(obj, path)
    depth_scale = None
    if "depth_scale" in obj:
        depth_scale = _number(obj, "depth_scale", path, "")
        if depth_scale <= 0:
            raise InputError(f"camera file: depth_scale must be positive, got {depth_scale}", path)
    color = None
    if "color" in obj:
        if not isinstance(obj["color"], dict):
            raise InputError("camera file: color must be an object with fx, fy, cx, cy", path)
        color = _intrinsics_from(obj["color"], path, "color.")
    depth_to_color = None
    if obj.get("depth_to_color") is not None:
        try:
            depth_to_color = np.asarray(obj["depth_to_color"], dtype=np.float64).reshape(4, 4)
        except (TypeError, ValueError):
            raise InputError("camera file: depth_to_color must be a 4x4 matrix", path) from None
        if not np.isfinite(depth_to_color).all() or not np.allclose(depth_to_color[3], [0, 0, 0, 1]):
            raise InputError("camera file: depth_to_color must be a finite 4x4 rigid transform with "
                             "last row 0 0 0 1", path)
    return CameraParams(depth=depth, depth_scale=depth_scale, color=color, depth_to_color=depth_to_color,
                        source=path)


def find_camera_file(*folders: str | Path) -> Path | None:
    """The first camera file (``CAMERA_FILE_NAMES`` order) in the first folder that has one."""
    seen: set[Path] = set()
    for folder in folders:
        folder = Path(folder)
        if folder in seen:
            continue
        seen.add(folder)
        for name in CAMERA_FILE_NAMES:
            candidate = folder / name
            if candidate.is_file():
                return candidate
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
    """The camera file beside a pair (depth folder, colour folder, then their common parent)."""
    folders = [pair.depth.parent, pair.color.parent]
    if pair.depth.parent.name == "depth":
        folders.append(pair.depth.parent.parent)
    found = find_camera_file(*folders)
    return None if found is None else read_camera_file(found)


def read_rgbd(path: str | Path, *, depth_scale: float | None = None,
              camera: CameraParams | None = None, drop_nan: bool = False) -> Frame:
    """Read an RGB-D pair (given either file) into an organised ``Frame``.

    Args:
        path: the colour or the depth PNG of the pair.
        depth_scale: metres per depth unit; overrides the camera file's (default 0.001).
        camera: intrinsics to use instead of looking for a camera file.
        drop_nan: return only pixels with a depth reading (unorganised, pixel order kept).

    Returns an organised frame (``shape`` = image size) with NaN points where depth is 0, colours
    for every pixel, ``intrinsics`` the camera the points are in, ``source`` the colour file and
    ``meta`` with ``color_path``, ``depth_path``, ``depth_scale``, ``camera_file``.

    Raises ``InputError`` naming the offending file for a missing partner, an 8-bit or multi-channel
    depth PNG, depth/colour size mismatch (without ``depth_to_color``), a malformed camera file or a
    depth image with no reading at all. Warns ``DefaultIntrinsicsWarning`` when no camera file exists.
    """
    pair = find_rgbd_pair(path)
    depth = read_depth_png(pair.depth)
    color = read_color_png(pair.color)
    h, w = depth.shape
    if camera is None:
        camera = camera_for(pair)
    if camera is None:
        warnings.warn(f"{pair.depth.parent}: no {' / '.join(CAMERA_FILE_NAMES)} beside {pair.depth.name}; "
                      "using Kinect v1 intrinsics fx=fy=525, cx=319.5, cy=239.5", DefaultIntrinsicsWarning,
                      stacklevel=2)
        camera = CameraParams(depth=Intrinsics())
    scale = depth_scale if depth_scale is not None else (camera.depth_scale or DEFAULT_DEPTH_SCALE)
    if not scale > 0:
        raise ValueError(f"depth_scale must be positive, got {scale}")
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
    meta = {"color_path": pair.color, "depth_path": pair.depth, "depth_scale": scale,
            "camera_file": camera.source}
    frame = Frame(points=points, colors=color.reshape(-1, 3), shape=z.shape, intrinsics=intrinsics,
                  source=pair.color, meta=meta)
    return frame.dropna() if drop_nan else frame


# ----------------------------------------------------------------------------- writing

def _write_atomic(path: Path, data: bytes) -> None:
    try:
        atomic.write_bytes(path, data, durable=False)  # as write_pcd: captures write many files
    except OSError as exc:
        raise InputError(f"cannot write file ({exc.strerror or exc})", path) from None


def camera_json(intrinsics: Intrinsics, depth_scale: float) -> dict:
    """The ``camera.json`` object ``write_rgbd`` writes for these intrinsics."""
    return {"fx": intrinsics.fx, "fy": intrinsics.fy, "cx": intrinsics.cx, "cy": intrinsics.cy,
            "width": intrinsics.width, "height": intrinsics.height, "depth_scale": depth_scale}


def write_rgbd(stem_path: str | Path, frame: Frame, *, depth_scale: float = DEFAULT_DEPTH_SCALE,
               camera_file: bool = True) -> RgbdFiles:
    """Write an organised frame as ``<stem>_rgb.png`` + 16-bit ``<stem>_depth.png`` (+ ``camera.json``).

    Args:
        stem_path: e.g. ``out/frame_0001`` -> ``out/frame_0001_rgb.png``, ``out/frame_0001_depth.png``.
        frame: organised (``shape`` set), with ``colors``. Only each point's z is stored; ``read_rgbd``
            recomputes x, y from the intrinsics, so the frame should be a depth image's back-projection.
        depth_scale: metres per depth unit (0.001 = millimetres). z is rounded to the nearest unit;
            NaN, z <= 0 and z beyond 65535 units are written as 0 (no reading).
        camera_file: also write ``camera.json`` in the same folder (``frame.intrinsics``, or the Kinect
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
        ok, encoded = cv2.imencode(".png", image)
        if not ok:
            raise InputError("cannot encode PNG", target)
        _write_atomic(target, encoded.tobytes())
    written_camera = None
    if camera_file:
        intrinsics = frame.intrinsics or Intrinsics().scaled(w, h)
        intrinsics = _sized(intrinsics, w, h)
        written_camera = stem_path.parent / CAMERA_FILE_NAMES[0]
        text = json.dumps(camera_json(intrinsics, depth_scale), indent=2) + "\n"
        _write_atomic(written_camera, text.encode())
    return RgbdFiles(color=color_path, depth=depth_path, camera=written_camera)
