"""Camera files of the common RGB-D datasets, where to find them, and what to assume without one.

Every form below is read into one ``CameraParams`` (depth-camera ``Intrinsics``, metres per depth
unit, optional colour camera and depth-to-colour transform):

=========================================  ==================================================================
form                                       keys (any extra key is ignored)
=========================================  ==================================================================
kinrec ``camera.json``                     ``fx fy cx cy`` [``width height depth_scale color depth_to_color``]
NVlabs ``camera_params.json``              ``fx fy x_offset y_offset img_width img_height``
RealSense ``intrinsics.json``              ``fx fy ppx ppy width height`` [``depth_scale``]
a camera matrix                            ``K`` or ``cam_K`` (3x3, or 9 numbers row-major)
Open3D ``PinholeCameraIntrinsic`` JSON     ``intrinsic_matrix`` (9 numbers, column-major) ``width height``
ROS ``camera_info`` YAML                   ``K``/``k`` or ``camera_matrix: {data}``; ``width``/``image_width``
BOP ``camera.json``                        ``fx fy cx cy width height depth_scale`` (mm per unit)
BOP ``scene_camera.json``                  ``{"<frame id>": {"cam_K": [...9], "depth_scale": mm per unit}}``
YCB-Video / GraspNet ``meta.mat``          ``intrinsic_matrix`` (3x3) ``factor_depth`` (units per metre)
=========================================  ==================================================================

Depth units: ``factor_depth`` is depth units per metre (YCB-Video's 10000 = 0.1 mm units).
``depth_scale`` is metres per unit in kinrec's and RealSense's files (0.001) but millimetres per unit
in BOP's (1.0, 0.1); the two are told apart by the file's form: BOP's files carry ``cam_K`` or are
keyed by frame id, and a flat file's ``depth_scale`` above 0.01 can only be BOP's (metres per unit
above 1 cm would make a 16-bit depth image reach past 655 m, which no RGB-D camera measures).

A frame's camera file is searched (``find_camera_file``) beside the frame (per-frame ``<stem>-meta.mat``
first, then BOP's ``scene_camera.json`` above ``depth/``), then ``CAMERA_FILE_NAMES`` in the depth
and colour folders and up to ``SEARCH_LEVELS`` folders above (a dataset's root ``camera.json`` is
found from its object subfolders). Without one, ``default_intrinsics`` keeps square pixels (the
Kinect v1 field of view at the image's width) and ``DefaultIntrinsicsWarning`` says the values used.

Every number is checked (finite, in a plausible range), files are size-limited and parsing errors
(nesting too deep, integers too long for a float) become one-line ``InputError``s naming the file.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from kinrec.errors import InputError
from kinrec.frame import KINECT_FX, Intrinsics
from kinrec.io.textfiles import parse_json, read_text

__all__ = ["ACCEPTED_FORMS", "BOP_SCENE_CAMERA", "CAMERA_FILE_NAMES", "CameraParams", "DefaultIntrinsicsWarning",
           "PER_FRAME_CAMERA_FILES", "SEARCH_LEVELS", "camera_from_mapping", "check_depth_scale",
           "default_intrinsics", "find_camera_file", "parse_intrinsics", "read_camera_file", "resolve_camera"]

CAMERA_FILE_NAMES = ("camera.json", "camera_params.json", "intrinsics.json", "camera_info.yaml",
                     "camera_info.yml", "camera.yaml", "meta.mat")
PER_FRAME_CAMERA_FILES = ("{stem}-meta.mat", "{stem}_camera.json")  # YCB-Video; kinrec per frame
BOP_SCENE_CAMERA = "scene_camera.json"
SEARCH_LEVELS = 4
"""Folders above a frame's own searched for a camera file: ``dataset/category/instance/rgb/`` is 4 deep."""
MAX_FILE_BYTES = 4 << 20
"""Camera files are a few hundred bytes (BOP's scene_camera.json ~1 MB for 1000 frames): larger is not one."""
FOCAL_RANGE = (1.0, 1e5)
"""Focal lengths (pixels) outside this are no camera: 1e5 px is a 0.5 degree field of view at 1000 px."""
CENTER_LIMIT = 1e5
SIZE_LIMIT = 100_000
SCALE_RANGE = (1e-7, 1.0)
"""Metres per depth unit: 0.1 micrometre to 1 metre covers every integer depth encoding in use."""

ACCEPTED_FORMS = ("fx, fy, cx, cy (or x_offset, y_offset / ppx, ppy for cx, cy); K or cam_K (3x3 or 9 numbers, "
                  "row-major); intrinsic_matrix (Open3D, 9 numbers column-major); ROS camera_info "
                  "(K/k or camera_matrix.data); BOP scene_camera.json; meta.mat with intrinsic_matrix "
                  "and factor_depth")
_CENTER_KEYS = (("cx", "cy"), ("x_offset", "y_offset"), ("ppx", "ppy"))
_SIZE_KEYS = (("width", "height"), ("img_width", "img_height"), ("image_width", "image_height"))
_MATRIX_KEYS = ("K", "k", "cam_K", "intrinsic_matrix", "camera_matrix")


class DefaultIntrinsicsWarning(UserWarning):
    """No camera file was found for an RGB-D frame; square-pixel Kinect v1 defaults were used."""


@dataclass(frozen=True)
class CameraParams:
    """A camera file's contents.

    Attributes:
        depth: intrinsics of the depth camera (width/height 0 when the file does not say).
        depth_scale: metres per depth unit, or None when the file does not say.
        color: intrinsics of the colour camera, or None (same as ``depth``).
        depth_to_color: (4, 4) float64 rigid transform from depth to colour camera, or None.
        source: the file read (None for defaults or ``--intrinsics``).
        form: which form it was read as (``kinrec``, ``bop``, ``open3d``, ``ros``, ``mat``, ``default``, ...).
    """

    depth: Intrinsics
    depth_scale: float | None = None
    color: Intrinsics | None = None
    depth_to_color: np.ndarray | None = None
    source: Path | None = None
    form: str = "kinrec"


# ----------------------------------------------------------------------------- checked values

def _number(value: Any, what: str, path: Path | None, lo: float = -math.inf, hi: float = math.inf) -> float:
    """A finite float in [lo, hi] from JSON/YAML/MATLAB data, else a one-line ``InputError``."""
    if isinstance(value, np.ndarray) and value.size == 1:
        value = value.reshape(-1)[0]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"camera file: {what} must be a number, got {_short(value)}", path)
    try:
        number = float(value)
    except OverflowError:
        raise InputError(f"camera file: {what} is too large a number", path) from None
    if not math.isfinite(number):
        raise InputError(f"camera file: {what} must be a finite number, got {number}", path)
    if lo > 0 >= number:
        raise InputError(f"camera file: {what} must be positive, got {number:g}", path)
    if not lo <= number <= hi:
        raise InputError(f"camera file: {what} = {number:g} is outside the plausible range [{lo:g}, {hi:g}]", path)
    return number


def _size(value: Any, what: str, path: Path | None) -> int:
    number = _number(value, what, path, 1, SIZE_LIMIT)
    if number != int(number):
        raise InputError(f"camera file: {what} must be a whole number of pixels, got {number:g}", path)
    return int(number)


def _short(value: Any) -> str:
    text = repr(value) if not isinstance(value, dict | list) else type(value).__name__
    return text if len(text) <= 40 else text[:37] + "..."


def _matrix3(value: Any, what: str, path: Path | None, *, column_major: bool) -> np.ndarray:
    """(3, 3) float64 camera matrix from nested 3x3, 9 numbers (row- or column-major) or ROS's
    ``{rows, cols, data}``; checked to be [[fx, s, cx], [0, fy, cy], [0, 0, 1]]."""
    if isinstance(value, Mapping):
        value = value.get("data")
    if isinstance(value, np.ndarray):
        value = value.tolist() if value.size == 9 else None
    flat: list[Any] | None = None
    if isinstance(value, list) and len(value) == 9:
        flat = value
        if column_major:  # Open3D writes the matrix column by column
            flat = [value[c * 3 + r] for r in range(3) for c in range(3)]
    elif isinstance(value, list) and len(value) == 3 and all(isinstance(r, list) and len(r) == 3 for r in value):
        flat = [v for row in value for v in row]
    if flat is None:
        raise InputError(f"camera file: {what} must be a 3x3 matrix or 9 numbers, got {_short(value)}", path)
    m = np.array([_number(v, f"{what}[{i}]", path) for i, v in enumerate(flat)], dtype=np.float64).reshape(3, 3)
    if not (np.allclose(m[2], [0, 0, 1]) and m[1, 0] == 0):
        order = "column-major" if column_major else "row-major"
        raise InputError(f"camera file: {what} read {order} is not a camera matrix [[fx, s, cx], [0, fy, cy], "
                         f"[0, 0, 1]] (got rows {m.tolist()})", path)
    return m


def _intrinsics(obj: Mapping, path: Path | None, where: str = "") -> tuple[Intrinsics, str]:
    """Intrinsics of one mapping (module table) and the form recognised."""
    key = next((k for k in _MATRIX_KEYS if obj.get(k) is not None), None)
    form = "kinrec"
    if key is not None:
        # Open3D's JSON stores intrinsic_matrix as 9 numbers column by column; every other flat
        # 9-list (ROS K, BOP cam_K, kinrec K) is row by row; a nested 3x3 reads as written.
        column_major = key == "intrinsic_matrix" and isinstance(obj[key], list) and len(obj[key]) == 9
        m = _matrix3(obj[key], where + key, path, column_major=column_major)
        fx, fy, cx, cy = m[0, 0], m[1, 1], m[0, 2], m[1, 2]
        form = {"cam_K": "bop", "intrinsic_matrix": "open3d", "camera_matrix": "ros", "k": "ros"}.get(key, form)
    else:
        centre = next((pair for pair in _CENTER_KEYS if all(k in obj for k in pair)), None)
        if "fx" not in obj or "fy" not in obj or centre is None:
            shown = ", ".join(sorted(str(k) for k in obj)[:12]) or "none"
            raise InputError(f"camera file: {where or ''}no intrinsics in a known form (keys: {shown}); "
                             f"accepted: {ACCEPTED_FORMS}", path)
        fx, fy = (obj[k] for k in ("fx", "fy"))
        cx, cy = (obj[k] for k in centre)
        form = {"x_offset": "nvlabs", "ppx": "realsense"}.get(centre[0], form)
    fx = _number(fx, where + "fx", path, *FOCAL_RANGE)
    fy = _number(fy, where + "fy", path, *FOCAL_RANGE)
    cx = _number(cx, where + "cx", path, -CENTER_LIMIT, CENTER_LIMIT)
    cy = _number(cy, where + "cy", path, -CENTER_LIMIT, CENTER_LIMIT)
    width = height = 0
    size = next((pair for pair in _SIZE_KEYS if all(obj.get(k) is not None for k in pair)), None)
    if size is not None:
        width, height = (_size(obj[k], where + k, path) for k in size)
    return Intrinsics(fx, fy, cx, cy, width, height), form


def _is_bop_scene_camera(obj: Mapping) -> bool:
    return bool(obj) and all(isinstance(k, str) and k.isdigit() and isinstance(v, Mapping) for k, v in obj.items())


def camera_from_mapping(obj: Any, path: Path | None = None, *, frame_id: int | None = None) -> CameraParams:
    """Read parsed camera-file data (a JSON/YAML mapping or a ``meta.mat``'s variables) in any form
    of the module table. ``frame_id`` picks the entry of a BOP ``scene_camera.json``.

    Raises ``InputError`` naming ``path`` for an unknown form (listing the accepted ones) or a bad value.
    """
    if not isinstance(obj, Mapping):
        raise InputError(f"camera file must hold a JSON object (a YAML mapping), got {_short(obj)}", path)
    bop_scene = _is_bop_scene_camera(obj)
    if bop_scene:
        if frame_id is None or str(frame_id) not in obj:
            raise InputError(f"camera file: BOP scene_camera.json has no entry for frame {frame_id} "
                             f"(frames {min(obj, key=int)}..{max(obj, key=int)})", path)
        obj = obj[str(frame_id)]
    nested = isinstance(obj.get("depth"), Mapping) and not any(obj.get(k) is not None
                                                               for k in ("fx", *_MATRIX_KEYS))
    depth, form = _intrinsics(obj["depth"] if nested else obj, path, "depth." if nested else "")
    if bop_scene:
        form = "bop"
    depth_scale = None
    if obj.get("factor_depth") is not None:
        factor = _number(obj["factor_depth"], "factor_depth", path, 1.0 / SCALE_RANGE[1], 1.0 / SCALE_RANGE[0])
        depth_scale = 1.0 / factor  # depth units per metre
    elif obj.get("depth_scale") is not None:
        value = _number(obj["depth_scale"], "depth_scale", path, SCALE_RANGE[0], 1000.0)
        if form == "bop" or value > 0.01:
            form, depth_scale = "bop", value * 1e-3  # BOP: millimetres per unit
        else:
            depth_scale = value
    if depth_scale is not None and not SCALE_RANGE[0] <= depth_scale <= SCALE_RANGE[1]:
        raise InputError(f"camera file: depth scale {depth_scale:g} m per unit is implausible", path)
    color = None
    if obj.get("color") is not None:
        if not isinstance(obj["color"], Mapping):
            raise InputError("camera file: color must be an object with fx, fy, cx, cy", path)
        color, _ = _intrinsics(obj["color"], path, "color.")
    depth_to_color = None
    if obj.get("depth_to_color") is not None:
        rows = obj["depth_to_color"]
        if not (isinstance(rows, list) and len(rows) == 4 and all(isinstance(r, list) and len(r) == 4 for r in rows)):
            raise InputError("camera file: depth_to_color must be a 4x4 matrix", path)
        depth_to_color = np.array([[_number(v, f"depth_to_color[{i}][{j}]", path, -1e6, 1e6)
                                    for j, v in enumerate(r)] for i, r in enumerate(rows)], dtype=np.float64)
        if not np.allclose(depth_to_color[3], [0, 0, 0, 1]):
            raise InputError("camera file: depth_to_color must be a rigid transform with last row 0 0 0 1", path)
    return CameraParams(depth=depth, depth_scale=depth_scale, color=color, depth_to_color=depth_to_color,
                        source=path, form=form)


# ----------------------------------------------------------------------------- reading files

def _parse_json(path: Path) -> Any:
    return parse_json(read_text(path, "camera file", MAX_FILE_BYTES), path, "camera file")


def _parse_yaml(path: Path) -> Any:
    import yaml

    text = read_text(path, "camera file", MAX_FILE_BYTES)
    try:
        # ROS writes "---" after a message: take the first document that holds something.
        docs = [d for d in yaml.safe_load_all(text) if d is not None]
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        where = f" at line {line + 1}" if line is not None else ""
        raise InputError(f"camera file is not valid YAML{where}", path) from None
    except RecursionError:
        raise InputError("camera file is nested too deeply to be a camera file", path) from None
    except ValueError as exc:
        raise InputError(f"camera file holds an unreadable value ({str(exc)[:60]})", path) from None
    return docs[0] if docs else None


def _parse_mat(path: Path) -> dict:
    import scipy.io

    if path.stat().st_size > 64 * MAX_FILE_BYTES:
        raise InputError("meta.mat is too large to be a frame's metadata", path)
    try:
        data = scipy.io.loadmat(str(path), variable_names=("intrinsic_matrix", "factor_depth"))
    except NotImplementedError:
        raise InputError("meta.mat is a MATLAB v7.3 (HDF5) file; save it with -v7 or give --camera/--intrinsics",
                         path) from None
    except Exception as exc:  # noqa: BLE001 - scipy raises many types for a malformed file
        raise InputError(f"not a readable MATLAB file ({type(exc).__name__}: {str(exc)[:60]})", path) from None
    out: dict[str, Any] = {}
    if "intrinsic_matrix" in data:
        out["intrinsic_matrix"] = np.asarray(data["intrinsic_matrix"], dtype=np.float64)  # 3x3, row-major
    if "factor_depth" in data:
        out["factor_depth"] = np.asarray(data["factor_depth"], dtype=np.float64)
    if "intrinsic_matrix" not in out:
        raise InputError("meta.mat has no intrinsic_matrix", path)
    return out


def read_camera_file(path: str | Path, *, frame_id: int | None = None) -> CameraParams:
    """Read a camera file of any form of the module table: ``.json``, ``.yaml``/``.yml`` (ROS
    camera_info) or ``.mat`` (YCB-Video/GraspNet meta). ``frame_id``: the frame of a BOP
    ``scene_camera.json``.

    Raises ``InputError`` naming the file when it is unreadable, malformed, hostile (too deep, too
    large, non-finite or absurd numbers) or in no known form (the message lists the accepted ones).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("camera file not found" if not path.exists() else "camera file is not a file", path)
    suffix = path.suffix.lower()
    if suffix == ".mat":
        return replace(camera_from_mapping(_parse_mat(path), path), form="mat")
    obj = _parse_yaml(path) if suffix in (".yaml", ".yml") else _parse_json(path)
    params = camera_from_mapping(obj, path, frame_id=frame_id)
    return replace(params, form="ros") if suffix in (".yaml", ".yml") and params.form == "kinrec" else params


# ----------------------------------------------------------------------------- finding and defaults

def _search_folders(depth: Path, color: Path, root: Path | None, levels: int) -> list[Path]:
    folders = [depth.parent, color.parent]
    here = depth.parent
    stop = None if root is None else Path(root).resolve()
    for _ in range(levels):
        if stop is not None and here.resolve() == stop:
            break
        if here.parent == here:
            break
        here = here.parent
        folders.append(here)
    seen: set[Path] = set()
    return [f for f in folders if not (f.resolve() in seen or seen.add(f.resolve()))]


def find_camera_file(color: str | Path, depth: str | Path, stem: str, *, root: str | Path | None = None,
                     levels: int = SEARCH_LEVELS) -> tuple[Path, int | None] | None:
    """The camera file of one frame and the BOP frame id to read from it, or None.

    Order: per-frame files (``PER_FRAME_CAMERA_FILES``) beside the depth and colour images; BOP's
    ``scene_camera.json`` above ``depth/`` (frame id = the numeric stem); ``CAMERA_FILE_NAMES`` in
    the depth folder, the colour folder, then up to ``levels`` folders above (not past ``root``).
    """
    color, depth = Path(color), Path(depth)
    for folder in dict.fromkeys((depth.parent, color.parent)):
        for name in PER_FRAME_CAMERA_FILES:
            candidate = folder / name.format(stem=stem)
            if candidate.is_file():
                return candidate, None
    if depth.parent.name == "depth" and stem.isdigit():
        candidate = depth.parent.parent / BOP_SCENE_CAMERA
        if candidate.is_file():
            return candidate, int(stem)
    for folder in _search_folders(depth, color, None if root is None else Path(root), levels):
        for name in CAMERA_FILE_NAMES:
            candidate = folder / name
            if candidate.is_file():
                return candidate, None
    return None


def default_intrinsics(width: int, height: int) -> Intrinsics:
    """Square-pixel Kinect v1 intrinsics at any image size: the Kinect's horizontal field of view
    (fx = 525 at 640 px wide) and the image centre, so 1280x720 gets fx = fy = 1050, cx = 639.5,
    cy = 359.5 (not fy = 787.5, which stretching the 640x480 camera would give)."""
    f = KINECT_FX * width / 640.0
    return Intrinsics(f, f, (width - 1) / 2.0, (height - 1) / 2.0, width, height)


def parse_intrinsics(text: str) -> Intrinsics:
    """``"fx,fy,cx,cy"`` (the ``--intrinsics`` option) as ``Intrinsics`` (size taken from the image)."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 4:
        raise InputError(f"--intrinsics must be fx,fy,cx,cy (four numbers), got {text!r}")
    fx, fy = (_number(v, k, None, *FOCAL_RANGE) for k, v in zip(("fx", "fy"), values[:2]))
    cx, cy = (_number(v, k, None, -CENTER_LIMIT, CENTER_LIMIT) for k, v in zip(("cx", "cy"), values[2:]))
    return Intrinsics(fx, fy, cx, cy, 0, 0)


def check_depth_scale(value: float | str) -> float:
    """A ``--depth-scale`` (metres per depth unit) checked to be a plausible positive number."""
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"--depth-scale must be a number of metres per depth unit, got {value!r}") from None
    if not (math.isfinite(number) and SCALE_RANGE[0] <= number <= SCALE_RANGE[1]):
        raise InputError(f"--depth-scale must be metres per depth unit in [{SCALE_RANGE[0]:g}, {SCALE_RANGE[1]:g}] "
                         f"(0.001 = millimetres, 0.0001 = 0.1 mm), got {value!r}")
    return number


def resolve_camera(color: str | Path, depth: str | Path, stem: str, size: tuple[int, int], *,
                   camera: CameraParams | str | Path | None = None, intrinsics: Intrinsics | str | None = None,
                   root: str | Path | None = None, stacklevel: int = 3) -> CameraParams:
    """The camera of one RGB-D frame: ``intrinsics`` (``--intrinsics``) win, then ``camera`` (a
    ``CameraParams`` or a file, ``--camera``), then the file ``find_camera_file`` finds, then
    ``default_intrinsics`` at ``size`` = (width, height) with a ``DefaultIntrinsicsWarning`` saying
    the values used. A given ``intrinsics`` keeps the found file's depth scale and registration."""
    found: CameraParams | None
    if isinstance(camera, CameraParams):
        found = camera
    elif camera is not None:
        found = read_camera_file(camera, frame_id=int(stem) if stem.isdigit() else None)
    else:
        hit = find_camera_file(color, depth, stem, root=root)
        found = None if hit is None else read_camera_file(hit[0], frame_id=hit[1])
    if intrinsics is not None:
        intr = parse_intrinsics(intrinsics) if isinstance(intrinsics, str) else intrinsics
        if found is None:
            return CameraParams(depth=intr, form="given")
        return replace(found, depth=intr, color=None if found.depth_to_color is None else found.color)
    if found is not None:
        return found
    w, h = size
    intr = default_intrinsics(w, h)
    warnings.warn(f"{Path(depth).parent}: no camera file ({', '.join(CAMERA_FILE_NAMES[:3])}, ...) beside "
                  f"{Path(depth).name} or above it; assuming fx=fy={intr.fx:g}, cx={intr.cx:g}, cy={intr.cy:g} "
                  f"(Kinect v1 field of view at {w}x{h}, square pixels); give --intrinsics fx,fy,cx,cy "
                  "or --camera FILE",
                  DefaultIntrinsicsWarning, stacklevel=stacklevel)
    return CameraParams(depth=intr, form="default")
