"""Files of a recognised scene: the label image and an overlay with each object's name.

Reuses the segmentation writer's images (``kinrec.segment.export``): the same 16-bit label image
(pixel value i + 1 = object i) and the same outlines, labelled ``<index> <name>``.
"""

from __future__ import annotations

from pathlib import Path

import cv2

from kinrec.errors import InputError
from kinrec.frame import Frame
from kinrec.recognize.recognizer import RecognitionResult
from kinrec.segment.export import overlay_image


def write_recognition_images(out_dir: Path, stem: str, frame: Frame, result: RecognitionResult) -> list[Path]:
    """Write ``<stem>_labels.png`` (16-bit, i + 1 = object i) and ``<stem>_overlay.png`` (objects
    outlined, numbered and named) for an organised frame; nothing for unorganised ones or when the
    frame was not segmented. Returns the paths written."""
    if frame.shape is None or result.segmentation is None:
        return []
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create output folder ({exc.strerror})", out_dir) from None
    texts = {d.index: f"{d.index} {d.name}" for d in result.detections if d.index is not None}
    images = {f"{stem}_labels.png": result.segmentation.label_image(frame.shape),
              f"{stem}_overlay.png": cv2.cvtColor(overlay_image(frame, result.segmentation, texts),
                                                  cv2.COLOR_RGB2BGR)}
    failed = [name for name, image in images.items() if not cv2.imwrite(str(out_dir / name), image)]
    if failed:
        raise InputError("cannot write image", out_dir / failed[0])
    return [out_dir / name for name in images]
