"""Object masks given as PNG images beside RGB-D frames: instance-label images, one mask per object,
BOP's ``mask_visib/``; and the pixel boxes of masks.

An **instance-label PNG** holds one integer per pixel (8- or 16-bit, single channel): 0 background,
every other value one object (YCB-Video's ``<stem>-label.png``; kinrec's ``segment --out`` writes
``<stem>_labels.png`` in this form, which is not read back as ground truth).
Read with a frame it becomes ``Frame.labels``, so a ground-truth file's ``mask_labels`` name its values
exactly as they name a PCD's ``label`` field. ``LABEL_IMAGE_PATTERNS`` are the names looked for.

BOP (Hodan et al., ECCV 2018 / 2020) stores one visible-part mask per annotated object instance as
``mask_visib/<frame:06d>_<instance:06d>.png`` beside ``rgb/`` and ``depth/``; ``bop_label_image``
stacks them into one label image whose value ``i + 1`` is instance ``i`` (the order of
``scene_gt.json``'s list for the frame).
"""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np

from kinrec.errors import InputError

__all__ = ["LABEL_IMAGE_PATTERNS", "bop_label_image", "find_label_image", "mask_bbox", "read_label_image",
           "read_mask_image"]

# Beside the colour image, ``{stem}`` its frame stem; ``{name}`` the colour file's own name for folders.
LABEL_IMAGE_PATTERNS = ("{stem}-label.png", "{stem}_label.png", "{stem}.label.png", "label.png")
LABEL_FOLDERS = ("label", "labels", "instance")
BOP_MASK_FOLDER = "mask_visib"


def _read_single_channel(path: Path, what: str) -> np.ndarray:
    if not path.is_file():
        raise InputError(f"{what} not found", path)
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise InputError(f"{what} is not a readable image", path)
    if image.ndim == 3 and image.shape[2] > 1:
        if not (np.all(image[..., :1] == image[..., 1:3])):
            raise InputError(f"{what} has {image.shape[2]} different channels; need a single-channel (grey) "
                             "8- or 16-bit image", path)
        image = image[..., 0]  # a grey image saved as RGB
    return image.reshape(image.shape[0], image.shape[1])


def _check_shape(image: np.ndarray, shape: tuple[int, int] | None, path: Path, what: str) -> None:
    if shape is not None and image.shape != tuple(shape):
        raise InputError(f"{what} is {image.shape[1]}x{image.shape[0]} but the frame is {shape[1]}x{shape[0]}", path)


def read_label_image(path: str | Path, shape: tuple[int, int] | None = None) -> np.ndarray:
    """(H, W) int32 instance labels (0 = background) from an 8- or 16-bit single-channel PNG.

    shape: the frame's (H, W), checked. Raises ``InputError`` naming the file otherwise.
    """
    path = Path(path)
    image = _read_single_channel(path, "label image")
    if image.dtype not in (np.uint8, np.uint16):
        raise InputError(f"label image is {image.dtype.name}; need 8- or 16-bit integers", path)
    _check_shape(image, shape, path, "label image")
    return image.astype(np.int32)


def read_mask_image(path: str | Path, shape: tuple[int, int] | None = None) -> np.ndarray:
    """(H, W) bool object mask (non-zero = object) from a single-channel PNG (an alpha-free RGB
    grey image is accepted). Raises ``InputError`` naming the file for a bad image or size."""
    path = Path(path)
    image = _read_single_channel(path, "mask image")
    _check_shape(image, shape, path, "mask image")
    return image > 0


def find_label_image(color: str | Path, stem: str) -> Path | None:
    """The instance-label PNG of the frame whose colour image is ``color`` (``LABEL_IMAGE_PATTERNS``
    beside it, or ``label/<name>.png`` beside its ``rgb/`` folder), or None."""
    color = Path(color)
    folder = color.parent
    for pattern in LABEL_IMAGE_PATTERNS:
        if pattern == "label.png" and color.name.lower() != "color.png":
            continue  # a bare label.png belongs to the one frame of a color.png folder
        candidate = folder / pattern.format(stem=stem)
        if candidate.is_file() and candidate != color:
            return candidate
    for sub in LABEL_FOLDERS:
        candidate = folder.parent / sub / (color.stem + ".png")
        if folder.name in ("rgb", "color") and candidate.is_file():
            return candidate
    return None


def bop_label_image(depth: str | Path, stem: str, shape: tuple[int, int]) -> np.ndarray | None:
    """(H, W) int32 label image of a BOP frame from ``mask_visib/<frame>_<instance>.png`` (value
    i + 1 = instance i), or None when the frame is not in a BOP scene with visible masks.

    A pixel claimed by two masks (they overlap only where annotations disagree) keeps the first.
    """
    depth = Path(depth)
    folder = depth.parent.parent / BOP_MASK_FOLDER
    if depth.parent.name != "depth" or not stem.isdigit() or not folder.is_dir():
        return None
    pattern = re.compile(re.escape(f"{int(stem):06d}_") + r"(\d+)\.png\Z")
    found = sorted((int(m.group(1)), p) for p in folder.iterdir() if (m := pattern.match(p.name)))
    if not found:
        return None
    labels = np.zeros(shape, dtype=np.int32)
    for instance, path in found:
        mask = read_mask_image(path, shape) & (labels == 0)
        labels[mask] = instance + 1
    return labels


def mask_bbox(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    """(u0, v0, u1, v1) inclusive pixel box of a (H, W) bool mask, or None when it is empty."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    if not len(rows):
        return None
    return int(cols[0]), int(rows[0]), int(cols[-1]), int(rows[-1])
