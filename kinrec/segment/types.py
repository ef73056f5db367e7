"""What table-top segmentation hands to recognition: tables and the objects standing on them."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kinrec.frame import Intrinsics


@dataclass
class TablePlane:
    """A supporting plane a·x + b·y + c·z + d = 0, oriented so the camera (origin) has h > 0.

    Attributes:
        coefficients: (4,) float64 [a, b, c, d], unit normal, d > 0.
        hull: (M, 3) float32 convex-hull vertices of the table's inliers, on the plane, in order.
        n_inliers: inlier count (on the points the detector ran on, e.g. voxels).
    """

    coefficients: np.ndarray
    hull: np.ndarray
    n_inliers: int

    @property
    def normal(self) -> np.ndarray:
        return np.asarray(self.coefficients[:3], dtype=np.float64)

    def height(self, points: np.ndarray) -> np.ndarray:
        """Signed height (m) of (N, 3) points above the table (positive towards the camera)."""
        a = np.asarray(self.coefficients, dtype=np.float64)
        return np.asarray(points, dtype=np.float64) @ a[:3] + a[3]


@dataclass
class SceneObject:
    """One object found on a table.

    Attributes:
        index: rank in the scene (0 = largest), the ``i`` in label images (pixel value i + 1).
        indices: (K,) int64 indices of its points in the source frame (full resolution).
        points: (K, 3) float32; colors: (K, 3) uint8 or None.
        centroid: (3,) float64 mean of the points.
        size: (3,) float64 oriented extent [width, depth, height] (m): width >= depth across the
            table (minimum-area rectangle of the points projected on it), height above it.
        table: index into ``Segmentation.tables`` of the supporting table, or None.
        mask: (H, W) bool pixel mask (organised frames), else None.
        bbox: (u0, v0, u1, v1) inclusive pixel box (organised frames), else None.
    """

    index: int
    indices: np.ndarray
    points: np.ndarray
    colors: np.ndarray | None
    centroid: np.ndarray
    size: np.ndarray
    table: int | None = None
    mask: np.ndarray | None = None
    bbox: tuple[int, int, int, int] | None = None

    @property
    def n_points(self) -> int:
        return len(self.indices)


@dataclass
class Projection:
    """How an unorganised frame was put on a pixel grid.

    Attributes:
        source: "pixels" (the frame's stored (u, v)), "intrinsics" (the frame's camera) or
            "pinhole fit" (intrinsics recovered from the points).
        intrinsics: the camera used (image size = the grid's).
        pixel: (N,) int64 flat grid index (v * W + u) of each source point, -1 for a point that is not
            on the grid (non-finite, behind the camera, outside the image, or hidden by a nearer point).
    """

    source: str
    intrinsics: Intrinsics
    pixel: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return (self.intrinsics.height, self.intrinsics.width)


@dataclass
class Segmentation:
    """The result of segmenting one frame: tables, objects (largest first) and stage timings (ms).

    ``path`` says how the frame was read: "organised" (its own pixel grid), "projected" (an unorganised
    cloud put on a pixel grid, see ``projection``) or "unorganised" (no grid could be known: the
    dominant-plane method ran on the points).
    """

    tables: list[TablePlane]
    objects: list[SceneObject]
    ms: dict[str, float] = field(default_factory=dict)
    method: str = ""
    path: str = "organised"
    projection: Projection | None = None

    def point_labels(self, n_points: int) -> np.ndarray:
        """(n_points,) uint16 per point of the source frame: 0 none, i + 1 for the object with index i."""
        out = np.zeros(n_points, dtype=np.uint16)
        for obj in self.objects:
            out[obj.indices] = obj.index + 1
        return out

    def label_image(self, shape: tuple[int, int] | None = None) -> np.ndarray:
        """(H, W) uint16: 0 background, i + 1 for the object with index i, for an organised frame of that
        shape; without a shape, the projected grid of an unorganised frame (``projection``)."""
        if shape is None:
            if self.projection is None:
                raise ValueError("a label image needs the frame's shape or a projection")
            shape = self.projection.shape
            img = np.zeros(shape[0] * shape[1], dtype=np.uint16)
            for obj in self.objects:
                pix = self.projection.pixel[obj.indices]
                img[pix[pix >= 0]] = obj.index + 1
            return img.reshape(shape)
        return self.point_labels(shape[0] * shape[1]).reshape(shape)
