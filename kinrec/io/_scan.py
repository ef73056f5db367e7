"""Which files in a folder are frames: one entry per PCD, RGB-D pair or Washington crop view."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from kinrec.errors import InputError
from kinrec.io.naming import FOLDER_PAIRS, is_auxiliary_image
from kinrec.io.pcd import read_pcd_header
from kinrec.io.rgbd import find_rgbd_pair, is_depth_image_name
from kinrec.io.washington import find_washington_files, washington_stem

FrameKind = Literal["pcd", "rgbd", "washington"]


@dataclass(frozen=True)
class SkippedFile:
    """A file that looked like data but cannot be used as a frame, and why."""

    path: Path
    reason: str


def frame_kind(path: Path) -> FrameKind | None:
    """What kind of frame file ``path`` is by its name (no file is opened), or None."""
    suffix = path.suffix.lower()
    if suffix == ".pcd":
        return "pcd"
    if washington_stem(path) is not None:
        return "washington"
    if suffix == ".png" or (suffix in (".jpg", ".jpeg") and path.parent.name in ("rgb", "color")):
        return "rgbd"  # BOP keeps some colour images as rgb/*.jpg
    return None


def canonical_frame_file(path: Path) -> Path:
    """The one file that stands for a frame: the colour PNG of a pair, the ``*_crop.png`` of a
    Washington view, the PCD itself. Raises ``InputError`` when the partner files are missing."""
    kind = frame_kind(path)
    if kind == "rgbd":
        return find_rgbd_pair(path).color
    if kind == "washington":
        return find_washington_files(path).crop
    return path


def _visible_files(folder: Path) -> list[Path]:
    try:
        return sorted(p for p in folder.iterdir() if not p.name.startswith(".") and p.is_file())
    except OSError as exc:
        raise InputError(f"cannot list folder ({exc.strerror or exc})", folder) from None


def scan_folder(folder: Path) -> tuple[list[tuple[Path, FrameKind]], list[SkippedFile]]:
    """The frames directly in ``folder`` (plus its ``rgb/`` + ``depth/`` pairs, listed through their depth
    images so a BOP ``.jpg`` colour image is found too), sorted by file name.

    Returns (entries, skipped): entries are (canonical file, kind), one per frame; skipped are PCDs
    without x y z (descriptor files) and images whose partner files are missing. Files of other
    types are ignored. A PCD with a malformed header is listed (reading it raises the error).
    """
    found: dict[Path, FrameKind] = {}
    skipped: list[SkippedFile] = []
    files = _visible_files(folder)
    for color_dir, depth_dir in FOLDER_PAIRS:
        if (folder / color_dir).is_dir() and (folder / depth_dir).is_dir():
            files += [p for p in _visible_files(folder / depth_dir) if p.suffix.lower() == ".png"]
    for path in files:
        kind = frame_kind(path)
        if kind is None or (kind == "rgbd" and is_auxiliary_image(path)):
            continue  # label and mask images beside frames are not frames
        if kind == "pcd":
            try:
                header = read_pcd_header(path)
            except InputError:
                found[path] = kind
                continue
            if header.is_point_cloud:
                found[path] = kind
            else:
                fields = " ".join(header.fields)[:60]
                reason = f"not a point cloud (PCD fields: {fields}), e.g. a descriptor file"
                skipped.append(SkippedFile(path, reason))
            continue
        if kind == "washington" and not path.name.endswith("_crop.png"):
            continue  # the view is listed (or skipped) once, through its *_crop.png
        if kind == "rgbd" and is_depth_image_name(path):
            try:
                found[find_rgbd_pair(path).color] = kind  # the colour image stands for the frame
            except InputError as exc:
                skipped.append(SkippedFile(path, exc.message))
            continue
        try:
            found[canonical_frame_file(path)] = kind
        except InputError as exc:
            skipped.append(SkippedFile(path, exc.message))
    entries = sorted(found.items(), key=lambda item: (item[0].name, str(item[0])))
    return entries, skipped
