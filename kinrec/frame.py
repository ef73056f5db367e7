"""The one sensor-frame type every stage downstream of ``kinrec.io`` consumes."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

# Kinect v1 at VGA: the defaults every RGB-D paper here used (and the mOSD data's projection).
KINECT_FX = 525.0
KINECT_FY = 525.0
KINECT_CX = 319.5
KINECT_CY = 239.5


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of the depth camera (pixels), with image size when known.

    The one home of projection (``project``) and back-projection (``backproject``) in kinrec.
    """

    fx: float = KINECT_FX
    fy: float = KINECT_FY
    cx: float = KINECT_CX
    cy: float = KINECT_CY
    width: int = 640
    height: int = 480

    @classmethod
    def kinect_v1(cls) -> Intrinsics:
        return cls()

    @property
    def K(self) -> np.ndarray:  # noqa: N802 - the conventional name
        """(3, 3) float64 camera matrix."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1]], dtype=np.float64)

    def pixel_rays(self, width: int | None = None, height: int | None = None, *,
                   origin: tuple[int, int] = (0, 0), dtype: type = np.float32
                   ) -> tuple[np.ndarray, np.ndarray]:
        """The pinhole rays of a pixel grid, separated by axis: ``x = ru[u] z``, ``y = rv[v] z``.

        Parameters
        ----------
        width, height : int, optional
            Size of the grid (default: the camera's image size).
        origin : (2,) int
            Full-image pixel (u, v) of the grid's (0, 0), for a crop of the image.
        dtype : numpy float type
            Arithmetic of ``(u - cx) / fx`` (float32 as the OpenNI / PCL grabbers).

        Returns
        -------
        ru : (width,) array of ``dtype``
            ``(origin_u + i - cx) / fx``.
        rv : (height,) array of ``dtype``
            ``(origin_v + j - cy) / fy``.
        """
        width = self.width if width is None else width
        height = self.height if height is None else height
        ru = (np.arange(width, dtype=dtype) + dtype(origin[0]) - dtype(self.cx)) / dtype(self.fx)
        rv = (np.arange(height, dtype=dtype) + dtype(origin[1]) - dtype(self.cy)) / dtype(self.fy)
        return ru, rv

    def backproject(self, depth: np.ndarray, uv: np.ndarray | None = None, *,
                    origin: tuple[int, int] = (0, 0), dtype: type = np.float32) -> np.ndarray:
        """Camera-frame points of pixels with a depth: ``x = (u - cx) / fx z``, ``y = (v - cy) / fy z``.

        The inverse of ``project`` for points in front of the camera (as ``depth_image_proc`` /
        PCL's ``OpenNIGrabber`` convert depth images to clouds).

        Parameters
        ----------
        depth : (H, W) or, with ``uv``, (N,) array of float
            Depth in metres along +z; NaN, 0 or negative where the sensor had no reading.
        uv : (N, 2) array of float or int, optional
            Pixel (u, v) of each depth value; without it ``depth`` is an image and its pixel
            (i, j) is ``(origin_u + i, origin_v + j)``.
        origin : (2,) int
            Full-image pixel of the depth image's (0, 0), for crops (ignored with ``uv``).
        dtype : numpy float type
            Arithmetic precision (float32 as the OpenNI grabber; the result is float32 either way).

        Returns
        -------
        (H*W, 3) or (N, 3) array of float32
            Points in metres, row-major for an image (point ``j*W + i`` is pixel (i, j)), NaN rows
            where there is no reading.
        """
        z = np.asarray(depth, dtype=dtype)
        z = np.where(z > 0, z, dtype(np.nan))
        if uv is not None:
            pix = np.asarray(uv, dtype=dtype).reshape(-1, 2)
            if len(pix) != z.size:
                raise ValueError(f"{len(pix)} pixels for {z.size} depth values")
            z = z.reshape(-1)
            ru = (pix[:, 0] - dtype(self.cx)) / dtype(self.fx)
            rv = (pix[:, 1] - dtype(self.cy)) / dtype(self.fy)
            return np.stack([ru * z, rv * z, z], axis=1).astype(np.float32, copy=False)
        h, w = z.shape
        ru, rv = self.pixel_rays(w, h, origin=origin, dtype=dtype)
        points = np.empty((h, w, 3), dtype=np.float32)
        np.multiply(ru[None, :], z, out=points[..., 0], casting="same_kind")
        np.multiply(rv[:, None], z, out=points[..., 1], casting="same_kind")
        points[..., 2] = z
        return points.reshape(-1, 3)

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixel coordinates of camera-frame points: ``u = fx x / z + cx``, ``v = fy y / z + cy``.

        Parameters
        ----------
        points : (N, 3) array of float
            Camera-frame points; z <= 0 gives inf or NaN pixels (no warning), for callers to mask.

        Returns
        -------
        (N, 2) array of float64
            (u, v), unrounded (pixel centres are integers).
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        z = p[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.stack([self.fx * p[:, 0] / z + self.cx, self.fy * p[:, 1] / z + self.cy], axis=1)

    def scaled(self, width: int, height: int) -> Intrinsics:
        """The same camera at another resolution (e.g. the 320x240 OpenNI Dummy device)."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5,
                          (self.cy + 0.5) * sy - 0.5, width, height)


@dataclass
class Frame:
    """One RGB-D frame or point cloud, in the camera frame (metres, +z forward, +y down).

    Attributes:
        points: (N, 3) float32. For an organised frame N = H*W, row-major (point v*W + u is
            pixel (u, v)), with NaN rows where the sensor had no reading.
        colors: (N, 3) uint8 RGB, or None.
        shape: (H, W) when the points come from a depth image (organised), else None.
        intrinsics: the depth camera, when known.
        labels: (N,) int32 per-point label (e.g. the mOSD ``label`` field), or None.
        normals: (N, 3) float32 normals stored with the data, or None.
        pixels: (N, 2) int32 (u, v) the point came from, for unorganised views that carry it.
        source: the file (or device URI) the frame came from.
        timestamp: seconds, for streams; frame_index: position in a stream.
    """

    points: np.ndarray
    colors: np.ndarray | None = None
    shape: tuple[int, int] | None = None
    intrinsics: Intrinsics | None = None
    labels: np.ndarray | None = None
    normals: np.ndarray | None = None
    pixels: np.ndarray | None = None
    source: Path | str | None = None
    timestamp: float | None = None
    frame_index: int | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.points = np.ascontiguousarray(self.points, dtype=np.float32).reshape(-1, 3)
        n = len(self.points)
        if self.colors is not None:
            self.colors = np.ascontiguousarray(self.colors, dtype=np.uint8).reshape(-1, 3)
            if len(self.colors) != n:
                raise ValueError(f"colors has {len(self.colors)} rows for {n} points")
        if self.shape is not None:
            self.shape = (int(self.shape[0]), int(self.shape[1]))
            if self.shape[0] * self.shape[1] != n:
                raise ValueError(f"organised shape {self.shape} does not hold {n} points")
        for name in ("labels", "normals", "pixels"):
            arr = getattr(self, name)
            if arr is not None and len(arr) != n:
                raise ValueError(f"{name} has {len(arr)} rows for {n} points")

    def __len__(self) -> int:
        return len(self.points)

    @property
    def is_organized(self) -> bool:
        return self.shape is not None

    @property
    def finite_mask(self) -> np.ndarray:
        """(N,) bool: points whose x, y and z are all finite (PCL's ``isFinite``)."""
        p = self.points
        # Three column tests: ~10x faster than isfinite(p).all(axis=1) on a 640x480 cloud.
        return np.isfinite(p[:, 0]) & np.isfinite(p[:, 1]) & np.isfinite(p[:, 2])

    def select(self, mask_or_index: np.ndarray) -> Frame:
        """An unorganised frame of the selected points (bool mask or index array), order kept."""
        idx = np.asarray(mask_or_index)
        take = (lambda a: None if a is None else a[idx])
        return replace(self, points=self.points[idx], colors=take(self.colors), shape=None,
                       labels=take(self.labels), normals=take(self.normals),
                       pixels=take(self.pixels) if self.pixels is not None else self._pixels_of(idx),
                       meta=dict(self.meta))

    def _pixels_of(self, idx: np.ndarray) -> np.ndarray | None:
        if self.shape is None:
            return None
        flat = np.flatnonzero(idx) if idx.dtype == bool else idx
        h, w = self.shape
        return np.stack([flat % w, flat // w], axis=1).astype(np.int32)

    def dropna(self) -> Frame:
        """The finite points only, as an unorganised frame (input order kept, as PCL does)."""
        return self.select(self.finite_mask)

    def image(self, values: np.ndarray) -> np.ndarray:
        """Reshape per-point values (N, ...) onto the (H, W, ...) pixel grid of an organised frame."""
        if self.shape is None:
            raise ValueError("frame is not organised")
        values = np.asarray(values)
        return values.reshape(*self.shape, *values.shape[1:])
