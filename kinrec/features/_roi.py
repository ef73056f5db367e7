"""An object's region of interest in the RGB image (Neves et al.'s projection stage).

Each 3D object cluster becomes a pixel mask and a box in the colour image: an organised frame's
object already has one pixel per point (its indices into the H x W grid); an unorganised object's
points are projected through the pinhole intrinsics (``Intrinsics.project``), or placed by the
pixels they carry, and the gaps between the projected points (a voxel-filtered cloud leaves some)
closed morphologically. The depth and colour images are taken as registered (as the Kinect's and
the mOSD data's are).
"""

from __future__ import annotations

import numpy as np

from kinrec.frame import Intrinsics


def pixels_mask(pixels: np.ndarray, shape: tuple[int, int], *, close_px: int = 0) -> np.ndarray:
    """Pixel mask of an object's (u, v) pixels.

    Args:
        pixels: (N, 2) int or float (u, v) pixel coordinates (rounded to the nearest pixel); those
            outside the image are dropped.
        shape: (H, W) of the image.
        close_px: side of a square morphological close (``cv2.MORPH_CLOSE``) filling the gaps
            between sparse pixels; 0 or 1 for none.

    Returns:
        (H, W) bool.
    """
    import cv2

    h, w = shape
    uv = np.rint(np.asarray(pixels, dtype=np.float64).reshape(-1, 2)).astype(np.int64)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
    mask = np.zeros((h, w), np.uint8)
    mask[uv[inside, 1], uv[inside, 0]] = 1
    if close_px > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((close_px, close_px), np.uint8))
    return mask.astype(bool)


def project_mask(points: np.ndarray, intrinsics: Intrinsics, *, close_px: int = 5) -> np.ndarray:
    """Pixel mask of an unorganised object's points projected through pinhole intrinsics.

    Args:
        points: (N, 3) float camera-frame points (metres, z > 0; others are dropped).
        intrinsics: the camera (its ``width`` x ``height`` is the mask's size).
        close_px: as ``pixels_mask``; the default 5 closes the gaps of a 5 mm voxel cloud at ~1 m
            (5 mm is ~2.6 px at f = 525).

    Returns:
        (intrinsics.height, intrinsics.width) bool.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    p = p[np.isfinite(p).all(axis=1) & (p[:, 2] > 0)]
    return pixels_mask(intrinsics.project(p), (intrinsics.height, intrinsics.width), close_px=close_px)


def mask_box(mask: np.ndarray, *, pad: int = 0) -> tuple[slice, slice] | None:
    """The rows and columns of a mask's bounding box, ``pad`` pixels wider on each side (clipped).

    mask: (H, W) bool. Returns (rows, cols) slices, so ``image[rows, cols]`` is the ROI, or None for
    an empty mask.
    """
    m = np.asarray(mask, dtype=bool)
    rows, cols = np.flatnonzero(m.any(axis=1)), np.flatnonzero(m.any(axis=0))
    if not len(rows):
        return None
    h, w = m.shape
    return (slice(max(rows[0] - pad, 0), min(rows[-1] + pad + 1, h)),
            slice(max(cols[0] - pad, 0), min(cols[-1] + pad + 1, w)))


def crop_roi(image: np.ndarray, mask: np.ndarray, *, pad: int = 0) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """The ROI of an object: the image and mask cropped to the mask's (padded) box.

    Args:
        image: (H, W) or (H, W, C) image (e.g. uint8 RGB); mask: (H, W) bool.
        pad: extra pixels around the box (keypoint detectors need a border: ORB ignores 31 px).

    Returns:
        (image_roi, mask_roi, (u0, v0)): views into the inputs, and the ROI's top-left pixel. An
        empty mask gives empty (0, 0) crops at (0, 0).
    """
    box = mask_box(mask, pad=pad)
    if box is None:
        return image[:0, :0], np.asarray(mask, dtype=bool)[:0, :0], (0, 0)
    rows, cols = box
    return image[rows, cols], np.asarray(mask, dtype=bool)[rows, cols], (cols.start, rows.start)
