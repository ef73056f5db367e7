"""Reading sensor data into ``Frame``: PCD files, RGB + depth PNG pairs, Washington RGB-D crops.

``load_frame`` reads any of them by name; ``find_scenes`` turns files and folders given on the
command line into one entry per frame. Bad input raises ``InputError`` (one line, naming the file).
"""

from __future__ import annotations

from pathlib import Path

from kinrec.errors import InputError
from kinrec.frame import Frame, Intrinsics
from kinrec.io._scan import SkippedFile, canonical_frame_file, frame_kind, scan_folder
from kinrec.io.naming import is_pair_or_aux_folder
from kinrec.io.pcd import NotAPointCloudError, PcdHeader, read_pcd, read_pcd_header, write_pcd
from kinrec.io.read_options import current_read_options
from kinrec.io.rgbd import (
    CameraParams,
    DefaultIntrinsicsWarning,
    RgbdFiles,
    RgbdPair,
    depth_to_points,
    find_rgbd_pair,
    read_camera_file,
    read_rgbd,
    write_rgbd,
)
from kinrec.io.washington import WASHINGTON_INTRINSICS, find_washington_files, read_washington

__all__ = [
    "CameraParams", "DefaultIntrinsicsWarning", "Frame", "InputError", "Intrinsics", "NotAPointCloudError",
    "PcdHeader", "RgbdFiles", "RgbdPair", "SkippedFile", "WASHINGTON_INTRINSICS", "depth_to_points",
    "find_rgbd_pair", "find_scenes", "find_washington_files", "load_frame", "read_camera_file",
    "read_pcd", "read_pcd_header", "read_rgbd", "read_washington", "write_pcd", "write_rgbd",
]


def load_frame(path: str | Path, *, depth_scale: float | None = None, drop_nan: bool = False,
               intrinsics: Intrinsics | str | None = None, camera: CameraParams | str | Path | None = None,
               strict: bool | None = None, root: str | Path | None = None) -> Frame:
    """Read one frame, choosing the reader by the file's name.

    - ``*.pcd``: ``read_pcd`` (``depth_scale`` does not apply);
    - ``*_crop.png`` / ``*_depthcrop.png`` / ``*_maskcrop.png`` / ``*_loc.txt``: a Washington RGB-D
      Object view, ``read_washington`` (unorganised, masked points only);
    - any other ``*.png``: either image of an RGB-D pair, ``read_rgbd``.

    drop_nan: return only finite points (unorganised, order kept). For RGB-D pairs (``read_rgbd``):
    ``intrinsics`` (``Intrinsics`` or ``"fx,fy,cx,cy"``) and ``camera`` (a camera file of any form of
    ``kinrec.io.camera``) replace the camera file searched beside the frame and up to ``root``;
    ``strict`` makes a depth unit that looks wrong an error instead of a warning. Arguments left None
    take ``kinrec.io.read_options.current_read_options()`` (the CLI's options). Raises
    ``InputError`` naming the file for a missing file, a folder, an unsupported type, or anything the
    reader rejects.
    """
    path = Path(path)
    if path.is_dir():
        raise InputError("is a folder; give a frame file (.pcd or .png)", path)
    if not path.exists():
        raise InputError("file not found", path)
    defaults = current_read_options()
    depth_scale = defaults.depth_scale if depth_scale is None else depth_scale
    intrinsics = defaults.intrinsics if intrinsics is None else intrinsics
    camera = defaults.camera if camera is None else camera
    strict = defaults.strict if strict is None else strict
    kind = frame_kind(path)
    if kind == "pcd":
        return read_pcd(path, drop_nan=drop_nan)
    if kind == "washington":
        return read_washington(path, depth_scale=depth_scale)
    if kind == "rgbd":
        return read_rgbd(path, depth_scale=depth_scale, drop_nan=drop_nan, intrinsics=intrinsics, camera=camera,
                         strict=strict, root=root)
    raise InputError(f"unsupported file type {path.suffix or '(no extension)'!r}: expected a .pcd file, "
                     "an RGB-D .png pair or a Washington RGB-D crop", path)


def find_scenes(paths: str | Path | list[str | Path] | tuple[str | Path, ...], *,
                recursive: bool = False) -> list[Path]:
    """Expand files and folders into frame files, one per frame.

    A folder gives its PCDs (descriptor PCDs without x y z left out), one entry per RGB-D pair (the
    colour image; also pairs in ``rgb/`` + ``depth/`` subfolders) and one per Washington crop view
    (its ``*_crop.png``), sorted by file name; with ``recursive`` its subfolders follow, sorted. A
    file is kept (the depth image of a pair is replaced by its colour image). Order of ``paths`` is
    kept and duplicates are dropped. Raises ``InputError`` for a path that does not exist.
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    out: list[Path] = []
    seen: set[Path] = set()

    def add(p: Path) -> None:
        key = p.resolve()
        if key not in seen:
            seen.add(key)
            out.append(p)

    def expand(folder: Path) -> None:
        entries, _ = scan_folder(folder)
        for entry, _kind in entries:
            add(entry)
        if recursive:
            for sub in sorted(p for p in folder.iterdir() if p.is_dir() and not p.name.startswith(".")):
                if is_pair_or_aux_folder(sub):
                    continue
                expand(sub)

    for raw in paths:
        path = Path(raw)
        if path.is_dir():
            expand(path)
        elif path.exists():
            try:
                add(canonical_frame_file(path))
            except InputError:
                add(path)  # reading it will report what is missing
        else:
            raise InputError("no such file or folder", path)
    return out
