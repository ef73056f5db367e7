"""What table-top segmentation hands to recognition: tables and the objects standing on them."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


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
class Segmentation:
    """The result of segmenting one frame: tables, objects (largest first) and stage timings (ms)."""

    tables: list[TablePlane]
    objects: list[SceneObject]
    ms: dict[str, float] = field(default_factory=dict)
    method: str = ""

    def label_image(self, shape: tuple[int, int]) -> np.ndarray:
        """(H, W) uint16: 0 background, i + 1 for the object with index i."""
        img = np.zeros(shape[0] * shape[1], dtype=np.uint16)
        for obj in self.objects:
            img[obj.indices] = obj.index + 1
        return img.reshape(shape)
