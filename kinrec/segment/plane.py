"""Method "plane": the dominant-plane table-top segmenter of PCL's tutorials (reference README section 2).

NaN removal -> passthrough on z -> 5 mm voxel grid (for segmentation only) -> RANSAC plane (1 cm) ->
convex hull of the projected inliers -> polygonal prism (1-50 cm) -> Euclidean clustering (2 cm) ->
every full-resolution point joins its nearest clustered voxel within 2 cm.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from kinrec.frame import Frame
from kinrec.segment.config import SegmentConfig
from kinrec.segment.geometry import (
    convex_hull_on_plane,
    dot3,
    euclidean_clusters,
    in_prism,
    make_objects,
    project_to_plane,
    ransac_plane,
    voxel_centroids,
)
from kinrec.segment.timing import StageClock
from kinrec.segment.types import Segmentation, TablePlane


def workspace_indices(frame: Frame, config: SegmentConfig) -> np.ndarray:
    """(K,) int64 frame indices of finite points with z_min <= z <= z_max (PCL ``isFinite`` + PassThrough)."""
    pts = frame.points
    with np.errstate(invalid="ignore"):
        idx = np.flatnonzero((pts[:, 2] >= config.z_min) & (pts[:, 2] <= config.z_max))  # NaN z fails
    xy = pts[idx, :2]
    return idx[np.isfinite(xy[:, 0]) & np.isfinite(xy[:, 1])]


def dominant_plane(points: np.ndarray, config: SegmentConfig) -> tuple[TablePlane, np.ndarray]:
    """RANSAC dominant plane of (N, 3) points and its hull; returns the table and the (N,) inlier mask."""
    plane, inliers = ransac_plane(points, config.plane_distance, config.plane_iterations, config.seed,
                                  probability=config.plane_probability)
    hull = convex_hull_on_plane(project_to_plane(points[inliers], plane), plane)
    return TablePlane(coefficients=plane, hull=hull, n_inliers=int(inliers.sum())), inliers


def segment_plane(frame: Frame, config: SegmentConfig) -> Segmentation:
    """Segment one frame with the dominant-plane method. ``ms`` keys follow PCL's stages."""
    clock = StageClock()
    work = workspace_indices(frame, config)
    clock.lap("passthrough")
    if len(work) < 3:
        return Segmentation([], [], clock.done(), "plane")
    voxels = voxel_centroids(frame.points[work], config.voxel_leaf)
    clock.lap("voxel")
    if len(voxels) < 3:
        return Segmentation([], [], clock.done(), "plane")
    table, _ = dominant_plane(voxels, config)
    clock.lap("plane")
    above = voxels[in_prism(voxels, table, config.height_min, config.height_max)]
    clock.lap("hull_prism")
    clusters = euclidean_clusters(above, config.cluster_tolerance, config.cluster_min_size,
                                  config.cluster_max_size)
    clock.lap("cluster")
    groups = fullres_groups(frame.points, work, above, clusters, table, config)
    clock.lap("fullres")
    objects = make_objects(frame, groups, [table])
    clock.lap("objects")
    return Segmentation([table], objects, clock.done(), "plane")


def fullres_groups(points: np.ndarray, work: np.ndarray, voxels: np.ndarray, clusters: list[np.ndarray],
                   table: TablePlane, config: SegmentConfig) -> list[np.ndarray]:
    """Full-resolution members of voxel clusters (reference section 2, step 8).

    Every work-space point with height in [height_min, height_max] joins the cluster of its nearest
    clustered voxel if that voxel is within ``fullres_distance``. Returns frame index arrays per cluster
    (same order as ``clusters``; a cluster may come out empty only in degenerate cases).
    """
    if not clusters:
        return []
    h = dot3(points[work], table.coefficients[:3]) + np.float32(table.coefficients[3])
    cand = work[(h >= config.height_min) & (h <= config.height_max)]
    members = np.concatenate(clusters)
    owner = np.concatenate([np.full(len(c), k) for k, c in enumerate(clusters)])
    dist, nearest = cKDTree(voxels[members]).query(points[cand], k=1,
                                                     distance_upper_bound=config.fullres_distance)
    ok = np.isfinite(dist)
    cid = owner[nearest[ok]]
    cand = cand[ok]
    return [cand[cid == k] for k in range(len(clusters))]
