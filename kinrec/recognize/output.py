"""Files of a recognised scene: the label image and an overlay with each object's name.

The segmentation writer's files (``kinrec.segment.export.write_scene_images``): the 16-bit label image
(pixel value i + 1 = object i) and the outlines, labelled ``<index> <name>``; for an unorganised frame
``<stem>_labels.pcd`` (a ``label`` field per point) and, when it was put on a pixel grid, the images too.
"""

from __future__ import annotations

from pathlib import Path

from kinrec.frame import Frame
from kinrec.recognize.recognizer import RecognitionResult
from kinrec.segment.export import write_scene_images


def write_recognition_images(out_dir: Path, stem: str, frame: Frame, result: RecognitionResult) -> list[Path]:
    """Write the scene's label and overlay files (see the module doc) with each object's name; nothing
    when the frame was not segmented. Returns the paths written."""
    if result.segmentation is None:
        return []
    texts = {d.index: f"{d.index} {d.name}" for d in result.detections if d.index is not None}
    return write_scene_images(frame, result.segmentation, out_dir, stem, texts)
