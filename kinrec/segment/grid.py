"""Unorganised clouds back onto a pixel grid, so that the organised segmenter ("auto") can run on them.

A cloud saved without its image layout (PCD ``HEIGHT 1``, a tool's export) still holds the depth
camera's rays: point (x, y, z) came from pixel u = fx x / z + cx, v = fy y / z + cy. With the
intrinsics known (``Frame.intrinsics``), or stored pixels (``Frame.pixels``), or intrinsics recovered
from the points themselves by a pinhole fit (the ray slopes x / z of a depth image take the values
(u - cx) / fx for whole u only), every point goes back to its pixel, the nearest one winning where two
land on the same pixel (a z-buffer). What happened is reported in ``Projection.source``.
"""

from __future__ import annotations

import numpy as np

from kinrec.frame import Frame, Intrinsics
from kinrec.segment.config import SegmentConfig
from kinrec.segment.geometry import groups_by_label, make_objects
from kinrec.segment.timing import StageClock
from kinrec.segment.types import Projection, Segmentation

# A pinhole fit is accepted when this share of the points lies within FIT_TOLERANCE_PX of whole pixels.
FIT_SHARE = 0.99
FIT_TOLERANCE_PX = 0.05
_FIT_SAMPLE = 20000  # points the spacing and the line are estimated from (all are checked)
# A grid larger than this (pixels either way) is not a depth camera's image.
MAX_SIDE = 4096


def _fit_axis(slope: np.ndarray) -> tuple[float, float] | None:
    """(f, c) with f * slope + c whole numbers for nearly all (N,) ray slopes (x/z or y/z), or None.

    The spacing of neighbouring distinct slopes is 1/f (most columns of an image hold points), so the
    median spacing gives f roughly; each slope's whole pixel index then follows, and a least-squares line
    through (slope, index) gives f and c exactly.
    """
    sample = slope[:: max(1, len(slope) // _FIT_SAMPLE)]  # ~20k points still hit every column
    s = np.unique(np.round(sample, 7))
    if len(s) < 16:
        return None
    gaps = np.diff(s)
    gaps = gaps[gaps > 1e-6]
    if len(gaps) == 0:
        return None
    f0 = 1.0 / float(np.median(gaps))
    k = np.rint((sample - sample.min()) * f0)
    a = np.column_stack([sample, np.ones(len(sample))])
    (f, c), *_ = np.linalg.lstsq(a, k, rcond=None)
    if not np.isfinite(f) or f <= 0:
        return None
    if np.mean(_off_grid(f * slope + c) <= FIT_TOLERANCE_PX) < FIT_SHARE:
        return None
    return float(f), float(c)


def _off_grid(pix: np.ndarray) -> np.ndarray:
    """|pix - rint(pix)| of (N,) float64 pixel coordinates, computed in one scratch array."""
    out = np.rint(pix)
    np.subtract(pix, out, out=out)
    return np.abs(out, out=out)


def fit_pinhole(points: np.ndarray) -> Intrinsics | None:
    """Intrinsics under which (N, 3) camera-frame points fall on whole pixels (a depth image's grid), or
    None when they do not (a merged, filtered or resampled cloud).

    The Kinect v1 defaults (fx = fy = 525, cx = 319.5, cy = 239.5) are tried first: when they put the
    points on whole pixels of their 640x480 image, they are the answer (which keeps mOSD clouds on their
    own pixels, and costs one pass instead of a fit). Otherwise f and c are fitted per axis
    (``_fit_axis``) and the principal point is placed so that the points' pixels start at 0.
    """
    # Column by column, the ray slopes in float64 (no (N, 3) float64 copy; the same floats).
    pts = np.asarray(points)
    x, y, z = pts[:, 0], pts[:, 1], pts[:, 2]
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(z) & (z > 0)
    if not ok.all():
        x, y, z = x[ok], y[ok], z[ok]
    return _fit_rays(x, y, z)


def _fit_rays(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> Intrinsics | None:
    """``fit_pinhole`` of the (N,) coordinate columns of finite points in front of the camera."""
    if len(x) < 100:
        return None
    a, b = np.divide(x, z, dtype=np.float64), np.divide(y, z, dtype=np.float64)
    kinect = Intrinsics()
    if _kinect_fits(a, b, kinect):
        return kinect
    fu, fv = _fit_axis(a), _fit_axis(b)
    if fu is None or fv is None:
        return None
    (fx, cu), (fy, cv) = fu, fv
    u, v = np.rint(fx * a + cu), np.rint(fy * b + cv)
    cx, cy = cu - u.min(), cv - v.min()
    width, height = int(u.max() - u.min()) + 1, int(v.max() - v.min()) + 1
    if width > MAX_SIDE or height > MAX_SIDE:
        return None
    return Intrinsics(fx, fy, cx, cy, width, height)


def _kinect_fits(a: np.ndarray, b: np.ndarray, kinect: Intrinsics) -> bool:
    """Do the Kinect defaults put the points of (N,) float64 ray slopes x / z, y / z inside their image,
    ``FIT_SHARE`` of them within ``FIT_TOLERANCE_PX`` of whole pixels both ways?"""
    u = kinect.fx * a + kinect.cx
    if not (u.min() > -0.5 and u.max() < kinect.width - 0.5):
        return False
    v = kinect.fy * b + kinect.cy
    if not (v.min() > -0.5 and v.max() < kinect.height - 0.5):
        return False
    on = _off_grid(u) <= FIT_TOLERANCE_PX
    on &= _off_grid(v) <= FIT_TOLERANCE_PX
    return np.count_nonzero(on) / len(on) >= FIT_SHARE  # np.mean's float


def project_to_grid(frame: Frame) -> Projection | None:
    """Where each point of an unorganised frame lies on a pixel grid, or None when that cannot be known.

    Stored pixels are used first, then the frame's intrinsics, then a pinhole fit of the points.
    """
    p = frame.points
    finite = frame.finite_mask
    with np.errstate(invalid="ignore"):
        finite &= p[:, 2] > 0
    if frame.pixels is not None:
        uv = frame.pixels.astype(np.int64)
        ok = finite & (uv >= 0).all(axis=1)
        if ok.any():
            w, h = int(uv[ok, 0].max()) + 1, int(uv[ok, 1].max()) + 1
            intr = frame.intrinsics or Intrinsics()
            intr = Intrinsics(intr.fx, intr.fy, intr.cx, intr.cy, max(w, intr.width), max(h, intr.height))
            idx = np.flatnonzero(ok)
            return Projection("pixels", intr, _zbuffer(uv[idx, 1] * intr.width + uv[idx, 0], idx, p[:, 2], intr))
    source, intr = "intrinsics", frame.intrinsics
    if intr is None:
        every = finite.all()  # the usual case: fit the columns as they are (no second finite test)
        source, intr = "pinhole fit", (_fit_rays(p[:, 0], p[:, 1], p[:, 2]) if every else fit_pinhole(p[finite]))
        if intr is None:
            return None
    u, v = _rounded_pixels(p, intr)
    with np.errstate(invalid="ignore"):  # NaN (a non-finite point) fails every test
        ok = finite & (u >= 0) & (u < intr.width) & (v >= 0) & (v < intr.height)
    idx = np.flatnonzero(ok)
    if len(idx) < len(ok):
        u, v = u[idx], v[idx]
    v *= intr.width
    v += u  # whole numbers far below 2^53: exact
    return Projection(source, intr, _zbuffer(v.astype(np.int64), idx, p[:, 2], intr))


def _rounded_pixels(points: np.ndarray, intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """(N,) float64 rint(u), rint(v) of ``intr.project(points)`` (the same floats: fx x / z + cx in
    float64), column by column without its (N, 3) float64 copy; NaN or inf where the point has none."""
    z = points[:, 2].astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = []
        for col, f, c in ((0, intr.fx, intr.cx), (1, intr.fy, intr.cy)):
            pix = np.multiply(points[:, col], f, dtype=np.float64)
            pix /= z
            pix += c
            out.append(np.rint(pix, out=pix))
    return out[0], out[1]


def _zbuffer(flat: np.ndarray, idx: np.ndarray, z: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """(N,) int64 flat pixel of each point, from the (K,) int64 flat pixels ``flat`` of the points ``idx``
    on the grid: -1 where a nearer point took the pixel (or off the grid); equal depths: the first point
    wins."""
    pixel = np.full(len(z), -1, dtype=np.int64)
    if len(flat) == 0 or _distinct(flat, intr.width * intr.height):  # one point per pixel: none hidden
        pixel[idx] = flat
        return pixel
    order = np.lexsort((idx, z[idx], flat))  # by pixel, then nearest, then input order
    first = np.r_[True, flat[order][1:] != flat[order][:-1]]
    win = idx[order][first]
    pixel[win] = flat[order][first]
    return pixel


def _distinct(flat: np.ndarray, size: int) -> bool:
    """Are the (K,) pixels in [0, size) all different? (One bool scatter: cheaper than a count per pixel.)"""
    seen = np.zeros(size, dtype=bool)
    seen[flat] = True
    return np.count_nonzero(seen) == len(flat)


def organised_frame(frame: Frame, projection: Projection) -> Frame:
    """The frame's points on the grid of ``projection`` (NaN where no point landed), as an organised
    frame with the projection's intrinsics; ``labels`` and ``normals`` are not carried over."""
    h, w = projection.shape
    on = np.flatnonzero(projection.pixel >= 0)
    every = len(on) == len(frame)  # every point on the grid: no gather
    pix = projection.pixel if every else projection.pixel[on]
    pts = np.full((h * w, 3), np.nan, dtype=np.float32)
    # np.put: the same scatter as item assignment, about twice as fast (the pixels are distinct).
    np.put(_rows(pts), pix, _rows(frame.points) if every else np.take(_rows(frame.points), on))
    colors = None
    if frame.colors is not None:
        colors = np.zeros((h * w, 3), dtype=np.uint8)
        np.put(_rows(colors), pix, _rows(frame.colors) if every else np.take(_rows(frame.colors), on))
    return Frame(points=pts, colors=colors, shape=(h, w), intrinsics=projection.intrinsics,
                 source=frame.source, meta=dict(frame.meta))


def _rows(a: np.ndarray) -> np.ndarray:
    """(N,) view of a C-contiguous (N, 3) array with one opaque item per row: scattering whole rows
    through it is several times faster than through the 2-D array (the same bytes move)."""
    return np.ascontiguousarray(a).view(np.dtype((np.void, a.dtype.itemsize * a.shape[1]))).reshape(-1)


def unproject_segmentation(frame: Frame, projection: Projection, config: SegmentConfig) -> Segmentation:
    """Segment an unorganised frame with the organised segmenter on its projected grid ("auto"), and give
    the objects back as indices into the frame. A point hidden on its pixel by a nearer one joins that
    one's object when their depths are continuous (within ``depth_jump`` x z)."""
    from kinrec.segment.region import region_groups

    clock = StageClock()
    grid = organised_frame(frame, projection)
    clock.lap("project")
    tables, grid_groups, grid_table_of = region_groups(grid, config, clock)
    pixel = projection.pixel
    on = np.flatnonzero(pixel >= 0)
    hidden = _hidden_points(frame, projection)
    if len(hidden[0]) == 0:  # one point per pixel: each group's points are those of its pixels
        # 32-bit point indices (a cloud of fewer than 2^31 points): half the memory to fill and sort.
        index = np.int32 if len(frame) < np.iinfo(np.int32).max else np.int64
        point_of = np.full(len(grid), -1, dtype=index)
        if len(on) == len(pixel):
            point_of[pixel] = np.arange(len(pixel), dtype=index)
        else:
            point_of[pixel[on]] = on
        groups, table_of = [], []
        for g, t in zip(grid_groups, grid_table_of):
            pts = point_of[g]
            pts = np.sort(pts[pts >= 0])
            if len(pts):
                groups.append(pts)
                table_of.append(t)
    else:
        labels = np.zeros(len(grid), dtype=np.int64)  # per grid pixel: 0 none, k + 1 for group k
        for k, g in enumerate(grid_groups):
            labels[g] = k + 1
        point_label = np.zeros(len(frame), dtype=np.int64)
        point_label[on] = labels[pixel[on]]
        idx, pix = hidden
        zg = grid.points[pix, 2]
        with np.errstate(invalid="ignore"):
            near = np.abs(frame.points[idx, 2] - zg) <= config.depth_jump * zg
        point_label[idx[near]] = labels[pix[near]]
        groups = groups_by_label(np.where(point_label > 0, point_label, -1))
        table_of = [grid_table_of[int(point_label[g[0]]) - 1] for g in groups]
    clock.lap("unproject")
    objects = make_objects(frame, groups, tables, table_of)
    clock.lap("objects")
    ms = clock.done()
    return Segmentation(tables, objects, ms, "auto", path="projected", projection=projection)


def _hidden_points(frame: Frame, projection: Projection) -> tuple[np.ndarray, np.ndarray]:
    """(indices, flat pixels) of the finite points that fall on the grid but lost their pixel to a nearer
    point."""
    intr = projection.intrinsics
    off = projection.pixel < 0
    idx = np.flatnonzero(off & frame.finite_mask) if off.any() else np.flatnonzero(off)
    if len(idx) == 0:
        return idx, idx
    if projection.source == "pixels" and frame.pixels is not None:
        uv = frame.pixels[idx].astype(np.int64)
    else:
        with np.errstate(invalid="ignore", divide="ignore"):
            uv = np.rint(intr.project(frame.points[idx])).astype(np.int64)
    ok = (uv[:, 0] >= 0) & (uv[:, 0] < intr.width) & (uv[:, 1] >= 0) & (uv[:, 1] < intr.height)
    return idx[ok], uv[ok, 1] * intr.width + uv[ok, 0]
