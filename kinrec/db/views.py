"""What the model database holds, in memory: one record per training view, and the array form
recognition searches.

``ViewRecord`` is what training produces for one view; ``ModelViews`` is the column-wise set of
records that the recognisers query (loaded from the HDF5 file by ``kinrec.db.ModelDB``, or built
in memory, e.g. for leave-one-scene-out evaluation without writing 45 files).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from kinrec.db.clouds import LazyClouds

# Descriptor datasets and their lengths. Later pipelines (Hough spectrum, colour spectrum) add keys.
DESCRIPTOR_SIZES: dict[str, int] = {
    "vfh": 308,       # kinrec.features.vfh(..., binning="paper")
    "vfh_pcl": 308,   # binning="pcl" (PCL >= 1.10.1)
    "crh": 90,        # kinrec.features.crh
    "fpfh_hue": 255,  # kinrec.features.fpfh_hue
    "hs_hist": 30 * 32,  # kinrec.features.hs_histogram, flattened (hue bins x saturation bins)
}


@dataclass
class ViewRecord:
    """One training view of one object.

    Attributes:
        name: instance name (e.g. ``coke_can_1``); category: geometric class (``soda_can``);
        color: colour class (``cola``), "" when not given.
        descriptors: key -> (D,) float32, keys from ``DESCRIPTOR_SIZES``.
        cloud: (M, 3) float32 the view's points voxelised to 5 mm (for ICP and verification).
        cloud_normals: (M, 3) float32 normals of ``cloud`` (for verification), or None.
        centroid: (3,) float64; size: (3,) float64 [width, depth, height] (m);
        n_points: points of the full-resolution view.
        pose: (4, 4) float64 view pose when known (e.g. turntable angle), else None.
        source: file the view came from; time: ISO-8601 when trained; meta: free key/values.
    """

    name: str
    category: str
    color: str
    descriptors: dict[str, np.ndarray]
    cloud: np.ndarray
    centroid: np.ndarray
    size: np.ndarray
    n_points: int
    cloud_normals: np.ndarray | None = None
    pose: np.ndarray | None = None
    source: str = ""
    time: str = ""
    meta: dict[str, str] = field(default_factory=dict)


@dataclass
class ModelViews:
    """All views of a database as arrays (row i = view i).

    Attributes:
        names, categories, colors, sources: (V,) str arrays.
        descriptors: key -> (V, D) float32.
        centroids: (V, 3) float64; sizes: (V, 3) float64; n_points: (V,) int64.
        cloud_points: (sum M, 3) float32, cloud_offsets: (V + 1,) int64 — view i's cloud is
            ``cloud_points[cloud_offsets[i]:cloud_offsets[i + 1]]`` (ragged, as stored in HDF5);
            cloud_normals: same shape as cloud_points, or None. Read the clouds through
            ``cloud(i)`` / ``normals(i)``: with ``lazy_clouds`` (a large database, see
            ``kinrec.db.clouds``) cloud_points and cloud_normals are None and the views' clouds are
            read from the file on demand.
        poses: (V, 4, 4) float64, NaN where unknown.
        stats: per-database calibration figures (e.g. leave-one-view-out chi-square thresholds;
            JSON-able values, possibly nested, as stored by ``ModelDB.set_stats``).
        view_ids: (V,) int64 stable ids of the views in the database, or None when built in memory.
        lazy_clouds: the clouds read on demand (``kinrec.db.clouds.LazyClouds``), or None when
            they are in cloud_points / cloud_normals.
    """

    names: np.ndarray
    categories: np.ndarray
    colors: np.ndarray
    sources: np.ndarray
    descriptors: dict[str, np.ndarray]
    centroids: np.ndarray
    sizes: np.ndarray
    n_points: np.ndarray
    cloud_points: np.ndarray | None
    cloud_offsets: np.ndarray
    cloud_normals: np.ndarray | None
    poses: np.ndarray
    stats: dict[str, Any] = field(default_factory=dict)
    view_ids: np.ndarray | None = None
    lazy_clouds: LazyClouds | None = None

    def __len__(self) -> int:
        return len(self.names)

    def cloud(self, i: int) -> np.ndarray:
        """(M, 3) float32 voxelised cloud of view i."""
        if self.lazy_clouds is not None:
            return self.lazy_clouds.points(i)
        assert self.cloud_points is not None
        return self.cloud_points[self.cloud_offsets[i]:self.cloud_offsets[i + 1]]

    def normals(self, i: int) -> np.ndarray | None:
        """(M, 3) float32 normals of view i's cloud, or None when the views have no normals."""
        if self.lazy_clouds is not None:
            return self.lazy_clouds.normals(i)
        if self.cloud_normals is None:
            return None
        return self.cloud_normals[self.cloud_offsets[i]:self.cloud_offsets[i + 1]]

    @classmethod
    def from_records(cls, records: list[ViewRecord]) -> ModelViews:
        keys = sorted(set().union(*(r.descriptors for r in records))) if records else []
        for r in records:
            missing = set(keys) - set(r.descriptors)
            if missing:
                raise ValueError(f"view {r.source or r.name} lacks descriptors {sorted(missing)}")
        sizes = [len(r.cloud) for r in records]
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        has_normals = bool(records) and all(r.cloud_normals is not None for r in records)
        poses = np.full((len(records), 4, 4), np.nan)
        for i, r in enumerate(records):
            if r.pose is not None:
                poses[i] = r.pose
        empty3 = np.zeros((0, 3), np.float32)
        return cls(
            names=np.array([r.name for r in records], dtype=str),
            categories=np.array([r.category for r in records], dtype=str),
            colors=np.array([r.color for r in records], dtype=str),
            sources=np.array([r.source for r in records], dtype=str),
            descriptors={k: np.stack([np.asarray(r.descriptors[k], np.float32) for r in records])
                         for k in keys},
            centroids=np.array([r.centroid for r in records], dtype=np.float64).reshape(-1, 3),
            sizes=np.array([r.size for r in records], dtype=np.float64).reshape(-1, 3),
            n_points=np.array([r.n_points for r in records], dtype=np.int64),
            cloud_points=(np.concatenate([r.cloud for r in records]).astype(np.float32)
                          if records else empty3),
            cloud_offsets=offsets,
            cloud_normals=(np.concatenate([r.cloud_normals for r in records]).astype(np.float32)
                           if has_normals else None),
            poses=poses,
        )

    def subset(self, keep: np.ndarray) -> ModelViews:
        """The views where ``keep`` (bool (V,) or index array) holds, in order."""
        keep = np.asarray(keep)
        if keep.dtype == bool:
            if keep.shape != (len(self),):
                raise ValueError(f"boolean mask of shape {keep.shape} for {len(self)} views")
            idx = np.flatnonzero(keep)
        else:
            idx = keep.astype(np.int64).reshape(-1)  # an empty list arrives as float64
        lazy = None if self.lazy_clouds is None else self.lazy_clouds.subset(idx)
        points = normals = None
        if lazy is None:
            chunks = [self.cloud(i) for i in idx]
            points = np.concatenate(chunks) if chunks else np.zeros((0, 3), np.float32)
            if self.cloud_normals is not None:
                normals = (np.concatenate([self.normals(i) for i in idx]) if len(idx)
                           else np.zeros((0, 3), np.float32))
        counts = np.diff(self.cloud_offsets)[idx]
        offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        return ModelViews(
            names=self.names[idx], categories=self.categories[idx], colors=self.colors[idx],
            sources=self.sources[idx],
            descriptors={k: v[idx] for k, v in self.descriptors.items()},
            centroids=self.centroids[idx], sizes=self.sizes[idx], n_points=self.n_points[idx],
            cloud_points=points, cloud_offsets=offsets, cloud_normals=normals, poses=self.poses[idx],
            stats={},  # calibration belongs to the full set; recompute for a subset
            view_ids=None if self.view_ids is None else self.view_ids[idx], lazy_clouds=lazy,
        )
