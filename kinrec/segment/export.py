"""Writing a ``Segmentation`` out: JSON records, per-object PCDs, 16-bit label images, overlays, and the
labelled cloud of an unorganised scene; outputs are named by the scene's frame stem
(``kinrec.io.naming.frame_stem``: ``000004`` for ``000004-color.png``, ``scene`` for ``scene.pcd``)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from kinrec.errors import InputError
from kinrec.frame import Frame
from kinrec.io.naming import frame_stem
from kinrec.segment.types import Segmentation


def segmentation_path(seg: Segmentation) -> str:
    """How the frame was segmented: "organised", "projected (<how the grid was known>)" or "unorganised"."""
    return seg.path if seg.projection is None else f"{seg.path} ({seg.projection.source})"


def segmentation_record(seg: Segmentation, scene: str) -> dict:
    """One JSON-ready dict per scene: ``scene``, ``method``, ``tables`` (``plane``, ``inliers``,
    ``hull``), ``objects`` (``index``, ``n_points``, ``centroid``, ``size``, ``bbox``, ``table``),
    ``path`` (how the frame was read: organised, projected (with how), unorganised) and ``ms`` per
    stage."""
    return {
        "scene": scene,
        "method": seg.method,
        "tables": [{"plane": [round(float(v), 6) for v in t.coefficients], "inliers": int(t.n_inliers),
                    "hull": [[round(float(v), 4) for v in p] for p in t.hull]} for t in seg.tables],
        "objects": [{"index": o.index, "n_points": o.n_points,
                     "centroid": [round(float(v), 4) for v in o.centroid],
                     "size": [round(float(v), 4) for v in o.size],
                     "bbox": None if o.bbox is None else list(o.bbox), "table": o.table}
                    for o in seg.objects],
        "path": segmentation_path(seg),
        "ms": {k: round(float(v), 2) for k, v in seg.ms.items()},
    }


def label_image(seg: Segmentation, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) uint16: 0 background, i + 1 for object i (``Segmentation.label_image``)."""
    return seg.label_image(shape)


def overlay_image(frame: Frame, seg: Segmentation, texts: dict[int, str] | None = None) -> np.ndarray:
    """(H, W, 3) uint8 RGB picture of an organised frame: objects tinted, outlined and numbered (their
    ``index``, or ``texts[index]``, e.g. "0 milk"), the table(s) tinted lightly. Pixels without colour
    are drawn from depth (grey)."""
    if frame.shape is None:
        raise ValueError("an overlay needs an organised frame")
    h, w = frame.shape
    if frame.colors is not None:
        rgb = frame.image(frame.colors).copy()
    else:
        z = frame.image(frame.points[:, 2])
        finite = np.isfinite(z)
        grey = np.zeros((h, w), dtype=np.uint8)
        if finite.any():
            lo, hi = np.nanmin(z), np.nanmax(z)
            grey[finite] = (255 * (1 - (z[finite] - lo) / max(hi - lo, 1e-6))).astype(np.uint8)
        rgb = np.repeat(grey[:, :, None], 3, axis=2)
    out = rgb.astype(np.float32) * 0.6
    palette = _palette(len(seg.objects))
    labels = seg.label_image((h, w))
    for obj in seg.objects:
        m = labels == obj.index + 1
        out[m] = 0.45 * rgb[m] + 0.55 * palette[obj.index]
    out = out.astype(np.uint8)
    scale = max(1, round(min(h, w) / 480))
    font, size, thick = cv2.FONT_HERSHEY_SIMPLEX, 0.6 * scale, max(1, round(1.5 * scale))
    masks, texts_of = [], []
    for obj in seg.objects:  # every outline first, so that no outline crosses a label drawn before it
        m = (labels == obj.index + 1).astype(np.uint8)
        contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(out, contours, -1, tuple(int(c) for c in palette[obj.index]), 2 * scale)
        masks.append(m)
        texts_of.append(str(obj.index) if texts is None else texts.get(obj.index, str(obj.index)))
    sizes = [cv2.getTextSize(t, font, size, thick) for t in texts_of]
    pad = 3 * scale
    boxes = label_boxes(masks, [(tw + 2 * pad, th + base + 2 * pad) for (tw, th), base in sizes])
    for obj, text, ((_, th), _), (x0, y0, x1, y1) in zip(seg.objects, texts_of, sizes, boxes):
        colour = tuple(int(c) for c in palette[obj.index])
        cv2.rectangle(out, (x0, y0), (x1, y1), (0, 0, 0), -1)
        cv2.rectangle(out, (x0, y0), (x1, y1), colour, scale)
        cv2.putText(out, text, (x0 + pad, y0 + pad + th), font, size, (255, 255, 255), thick, cv2.LINE_AA)
    return out


def label_boxes(masks: list[np.ndarray], sizes: list[tuple[int, int]], candidates: int = 64
                ) -> list[tuple[int, int, int, int]]:
    """Where each object's label box goes: (x0, y0, x1, y1) pixel corners, inside the image.

    masks: (H, W) uint8 0/1 per object; sizes: (width, height) of each box. Each box is centred on one
    of the mask's ``candidates`` most interior pixels (farthest from its outline, with every pixel as
    interior as the last of them; the most interior first, ties in pixel order), the first whose box
    overlaps no box placed before it; the most interior one when every candidate overlaps. Objects
    are placed in order, so the first keep their best spot.
    """
    placed: list[tuple[int, int, int, int]] = []
    for m, (bw, bh) in zip(masks, sizes):
        h, w = m.shape
        inner = cv2.distanceTransform(m, cv2.DIST_L2, 3).ravel()
        k = min(candidates, int(np.count_nonzero(inner)))
        if k == 0:  # no pixel (an object off the grid): the image's corner, not a search of every pixel
            best = np.zeros(1, dtype=np.int64)
        else:
            least = np.partition(inner, inner.size - k)[inner.size - k]  # the k-th most interior distance
            best = np.flatnonzero(inner >= least)  # ties all in: a ridge of equally interior pixels
            best = best[np.lexsort((best, -inner[best]))]  # most interior first; ties by pixel order
        choice = None
        for pix in best:
            v, u = divmod(int(pix), w)
            x0 = int(np.clip(u - bw / 2, 0, max(w - bw - 1, 0)))
            y0 = int(np.clip(v - bh / 2, 0, max(h - bh - 1, 0)))
            box = (x0, y0, x0 + bw, y0 + bh)
            if choice is None:
                choice = box
            if not any(box[0] <= b[2] and b[0] <= box[2] and box[1] <= b[3] and b[1] <= box[3] for b in placed):
                choice = box
                break
        placed.append(choice)
    return placed


def _palette(n: int) -> np.ndarray:
    """(n, 3) uint8 distinct saturated colours (evenly spaced hues)."""
    hues = (np.arange(max(n, 1)) * 180 / max(n, 1) * 0.97 + 10).astype(np.uint8) % 180
    hsv = np.stack([hues, np.full_like(hues, 220), np.full_like(hues, 255)], axis=1).reshape(-1, 1, 3)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB).reshape(-1, 3)


def labelled_cloud(frame: Frame, seg: Segmentation) -> Frame:
    """The scene's points with a ``label`` per point (0 none, i + 1 = object i), for ``<stem>_labels.pcd``."""
    return replace(frame, labels=seg.point_labels(len(frame)).astype(np.int32))


def scene_images(frame: Frame, seg: Segmentation,
                 texts: dict[int, str] | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """(labels (H, W) uint16, overlay (H, W, 3) uint8 RGB) of a scene: on its own grid when organised,
    by projection when an unorganised frame was put on a grid (``seg.projection``), else None."""
    if frame.shape is not None:
        return seg.label_image(frame.shape), overlay_image(frame, seg, texts)
    if seg.projection is None:
        return None
    from kinrec.segment.grid import organised_frame

    grid = organised_frame(frame, seg.projection)
    pixel = seg.projection.pixel
    on_grid = [replace(o, indices=pixel[o.indices][pixel[o.indices] >= 0]) for o in seg.objects]
    grid_seg = replace(seg, objects=on_grid)
    return seg.label_image(), overlay_image(grid, grid_seg, texts)


def write_scene_images(frame: Frame, seg: Segmentation, out_dir: Path, stem: str,
                       texts: dict[int, str] | None = None) -> list[Path]:
    """Write ``<stem>_labels.png`` (16-bit) and ``<stem>_overlay.png`` when ``scene_images`` has them, and
    ``<stem>_labels.pcd`` for an unorganised frame; each file atomically, and none of them when one
    fails (a full disk leaves no label image without its overlay). Returns the paths written."""
    from kinrec.io.pcd import write_pcd
    from kinrec.io.rgbd import write_png

    _make_folder(out_dir)
    with _all_or_none() as written:
        if frame.shape is None:
            written.append(write_pcd(out_dir / f"{stem}_labels.pcd", labelled_cloud(frame, seg)))
        images = scene_images(frame, seg, texts)
        if images is not None:
            labels, overlay = images
            written.append(write_png(out_dir / f"{stem}_labels.png", labels))
            written.append(write_png(out_dir / f"{stem}_overlay.png", cv2.cvtColor(overlay, cv2.COLOR_RGB2BGR)))
    return written


def write_outputs(frame: Frame, seg: Segmentation, out_dir: Path, stem: str | None = None) -> list[Path]:
    """Write ``<stem>_object<i>.pcd`` per object and ``write_scene_images``' files, after removing this
    stem's outputs of an earlier run (``kinrec.io.naming.remove_stale_outputs``). ``stem`` defaults to
    the frame stem of ``frame.source`` (``frame_stem``). Returns the paths written."""
    from kinrec.io.naming import remove_stale_outputs
    from kinrec.io.pcd import write_pcd

    _make_folder(out_dir)
    if stem is None:
        stem = frame_stem(frame.source) if frame.source else "scene"
    remove_stale_outputs(out_dir, stem)
    with _all_or_none() as written:  # e.g. a full disk: leave no partial set of this scene's objects
        for obj in seg.objects:
            written.append(write_pcd(out_dir / f"{stem}_object{obj.index}.pcd", frame.select(obj.indices)))
        written += write_scene_images(frame, seg, out_dir, stem)
    return written


def _make_folder(out_dir: Path) -> None:
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create output folder ({exc.strerror})", out_dir) from None


@contextlib.contextmanager
def _all_or_none() -> Iterator[list[Path]]:
    """The list of paths a block writes; when the block raises ``InputError`` (a full disk), they
    are removed again, so a scene's outputs are all there or none is."""
    written: list[Path] = []
    try:
        yield written
    except InputError:
        for path in written:
            path.unlink(missing_ok=True)
        raise
