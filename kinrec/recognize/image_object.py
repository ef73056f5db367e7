"""An object's pixels, colours and grey image in its frame: the input of the 2D / 2.5D pipelines
(``hough``, ``color-hist``, ``sift``, ``orb``) and of their database descriptors.

An object is given by the indices of its points in a frame. In an organised frame every point is
one pixel; an unorganised frame's points go to the pixels they carry (``Frame.pixels``, e.g. a
training view cut out of an organised scene, or a PCD with ``u v``), or else are projected through
the intrinsics (Kinect v1 when unknown). The grey image is blanked outside the object's mask, so a
view cut out of a scene and the same object seen in a new scene give keypoints in the same
surroundings (black) whatever lay behind them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinrec.db.views import ModelViews
from kinrec.features import pixels_mask, project_mask
from kinrec.frame import Frame, Intrinsics
from kinrec.recognize.description import _column_max, _column_min
from kinrec.recognize.detection import Hypothesis


@dataclass(frozen=True)
class ImageObject:
    """One object in image form.

    mask: (H, W) bool its pixels; colors: (K, 3) uint8 RGB of its points (every point), or None;
    gray: (H, W) uint8 grey image, 0 outside ``mask`` (None without colours).
    """

    mask: np.ndarray
    colors: np.ndarray | None
    gray: np.ndarray | None


def _grid(frame: Frame) -> tuple[int, int]:
    if frame.shape is not None:
        return frame.shape
    k = frame.intrinsics or Intrinsics()
    return k.height, k.width


def image_object(frame: Frame, indices: np.ndarray | None = None, *, close_px: int = 3) -> ImageObject:
    """The object of ``frame`` made of points ``indices`` (default: every finite point), as an image.

    Args:
        frame: organised or unorganised frame.
        indices: (K,) int indices of the object's points.
        close_px: morphological close for unorganised frames whose points leave pixel gaps
            (voxel-filtered clouds); organised frames' masks are taken as they are.

    Returns:
        ``ImageObject``.
    """
    import cv2

    idx = np.flatnonzero(frame.finite_mask) if indices is None else np.asarray(indices, dtype=np.int64)
    h, w = _grid(frame)
    colors = None if frame.colors is None else frame.colors[idx]
    if frame.shape is not None:
        flat = np.zeros(h * w, bool)
        flat[idx] = True
        mask = flat.reshape(h, w)
        uv = None
    else:
        if frame.pixels is not None:
            uv = frame.pixels[idx].astype(np.float64)
            ok = (uv >= 0).all(axis=1)
        else:
            uv = (frame.intrinsics or Intrinsics()).project(frame.points[idx])
            ok = np.isfinite(uv).all(axis=1) & (frame.points[idx, 2] > 0)
        uv, colors = uv[ok], None if colors is None else colors[ok]
        mask = pixels_mask(uv, (h, w), close_px=close_px)
    gray = None
    if colors is not None and len(colors):
        g = cv2.cvtColor(np.ascontiguousarray(colors).reshape(-1, 1, 3), cv2.COLOR_RGB2GRAY).ravel()
        gray = np.zeros((h, w), np.uint8)
        if uv is None:
            gray.reshape(-1)[idx] = g
        else:
            u, v = np.rint(uv).astype(np.int64).T
            inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
            gray[v[inside], u[inside]] = g[inside]
    return ImageObject(mask=mask, colors=colors, gray=gray)


def points_image_object(points: np.ndarray, colors: np.ndarray | None, *, voxel: float) -> ImageObject:
    """An object known only by its (voxel-filtered) points: their projection through Kinect v1
    intrinsics, the gaps of a ``voxel`` grid closed (its pitch in pixels at the nearest point), and
    its colours (not placed: no grey image).

    points: (N, 3) float camera-frame points; colors: (M, 3) uint8 or None.
    """
    k = Intrinsics()
    p = np.asarray(points, dtype=np.float64)
    z = p[:, 2][p[:, 2] > 0]
    pitch = k.fx * voxel / float(z.min()) if len(z) and voxel > 0 else 1.0
    return ImageObject(mask=project_mask(p, k, close_px=int(np.ceil(pitch)) + 2), colors=colors, gray=None)


def _is_object_frame(frame: Frame, points: np.ndarray) -> bool:
    """True when ``frame``'s finite points span no more than ``points`` (+ 2 cm): the frame is the
    object's own view (a training view), not a whole scene."""
    finite = frame.finite_mask
    own = frame.points if finite.all() else frame.points[finite]  # a training view has no NaN left
    if not len(own) or not len(points):
        return False
    margin = 0.02
    return bool((_column_min(own) >= _column_min(points) - margin).all()
                and (_column_max(own) <= _column_max(points) + margin).all())


def described_image(d) -> ImageObject:
    """The image form of one described object (a ``kinrec.recognize.description.DescriptorInput``).

    - a scene object: ``d.frame`` is the whole organised frame and ``d.mask`` its pixels;
    - a training view: ``d.frame`` is the view itself (its points, colours and pixels);
    - otherwise the described points alone (``points_image_object``: a silhouette and the
      colours, no grey image).

    Made once per object and kept in ``d.shared``: the spectra and both keypoint kinds read it.
    """
    if "image" not in d.shared:
        d.shared["image"] = _described_image(d)
    return d.shared["image"]


def _described_image(d) -> ImageObject:
    frame, mask = d.frame, d.mask
    if frame is not None and mask is not None and frame.shape is not None:
        return image_object(frame, np.flatnonzero(np.asarray(mask).ravel()))
    if frame is not None and mask is None and frame.shape is None and _is_object_frame(frame, d.points):
        return image_object(frame)
    return points_image_object(d.points, d.colors, voxel=d.config.describe_voxel)


def top_hypotheses(models: ModelViews, score: np.ndarray, k: int, distance: np.ndarray | None = None
                   ) -> list[Hypothesis]:
    """The best view of each of the ``k`` best-scoring objects, best first.

    score: (V,) higher = better; views with a non-finite score are no candidates. distance: (V,)
    the hypotheses' ``distance`` (default 1 - score).
    """
    dist = 1.0 - score if distance is None else distance
    hyps, seen = [], set()
    for v in np.argsort(-score, kind="stable"):
        name = str(models.names[v])
        if name in seen or not np.isfinite(score[v]):
            continue
        seen.add(name)
        hyps.append(Hypothesis(name=name, category=str(models.categories[v]), color=str(models.colors[v]),
                               view_id=int(v), distance=float(dist[v]), score=float(score[v])))
        if len(hyps) >= max(k, 1):
            break
    return hyps
