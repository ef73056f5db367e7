"""Images for people and scripts: 16-bit label PNGs and outlined, numbered overlays on the RGB image."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from kinrec.frame import Frame

# Distinct, colour-blind-friendly outline colours (BGR for OpenCV), cycled.
_PALETTE = [(0, 114, 178), (230, 159, 0), (0, 158, 115), (204, 121, 167), (86, 180, 233),
            (213, 94, 0), (240, 228, 66), (0, 0, 0)]


def label_image(shape: tuple[int, int], objects: list[tuple[int, np.ndarray]]) -> np.ndarray:
    """(H, W) uint16: 0 background, ``index + 1`` on the pixels (flat point indices) of each object."""
    img = np.zeros(shape[0] * shape[1], dtype=np.uint16)
    for index, idx in objects:
        img[np.asarray(idx)] = index + 1
    return img.reshape(shape)


def write_label_image(path: Path, shape: tuple[int, int], objects: list[tuple[int, np.ndarray]]) -> None:
    """Write ``label_image`` as a 16-bit single-channel PNG."""
    cv2.imwrite(str(path), label_image(shape, objects))


def rgb_image(frame: Frame) -> np.ndarray:
    """(H, W, 3) uint8 BGR image of an organised frame (its colours, or depth shading without them)."""
    if frame.shape is None:
        raise ValueError("frame is not organised")
    h, w = frame.shape
    if frame.colors is not None:
        return np.ascontiguousarray(frame.colors.reshape(h, w, 3)[:, :, ::-1])
    z = frame.points[:, 2].reshape(h, w)
    ok = np.isfinite(z)
    g = np.zeros((h, w), np.uint8)
    if ok.any():
        lo, hi = np.percentile(z[ok], [1, 99])
        g[ok] = (255 * (1 - np.clip((z[ok] - lo) / max(hi - lo, 1e-6), 0, 1))).astype(np.uint8)
    return cv2.cvtColor(g, cv2.COLOR_GRAY2BGR)


def overlay(frame: Frame, objects: list[tuple[int, np.ndarray, str]]) -> np.ndarray:
    """BGR image with each object's outline drawn and its text (e.g. "0: milk") at its top-left.

    objects: (index, flat point indices, text).
    """
    img = rgb_image(frame)
    h, w = frame.shape  # type: ignore[misc]
    for index, idx, text in objects:
        mask = np.zeros(h * w, np.uint8)
        mask[np.asarray(idx)] = 255
        mask = mask.reshape(h, w)
        color = _PALETTE[index % len(_PALETTE)]
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(img, contours, -1, color, 2)
        ys, xs = np.nonzero(mask)
        if len(xs):
            x, y = int(xs.min()), max(int(ys.min()) - 6, 12)
            cv2.putText(img, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 3, cv2.LINE_AA)
            cv2.putText(img, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, color, 1, cv2.LINE_AA)
    return img


def write_overlay(path: Path, frame: Frame, objects: list[tuple[int, np.ndarray, str]]) -> None:
    cv2.imwrite(str(path), overlay(frame, objects))
