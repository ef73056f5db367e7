"""Method "tables": the RoboCup@Home thesis' table detector, several tables per frame.

1 cm voxels -> normals from the 10 nearest voxels (Open3D, oriented to the camera) -> voxels whose normal
is within 10 degrees of the expected table normal (given, or the dominant plane's) -> Euclidean clusters
of those at 5 cm = table candidates (at least 10 voxels, at least 20 cm across both ways) -> RANSAC plane
per candidate (1 cm, 100 iterations, stopping at 99% inliers) -> convex hull. Objects: the voxels over
each table's hull, clustered in 2-D on the table plane (5 cm), at least 6 cm high; then every
full-resolution point joins its nearest clustered voxel.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from kinrec.frame import Frame
from kinrec.segment.config import SegmentConfig
from kinrec.segment.geometry import (
    convex_hull_on_plane,
    dot3,
    euclidean_clusters,
    make_objects,
    orient_plane,
    plane_coordinates,
    points_in_hull_2d,
    project_to_plane,
    ransac_plane,
    voxel_centroids,
)
from kinrec.segment.plane import workspace_indices
from kinrec.segment.timing import StageClock
from kinrec.segment.types import Segmentation, TablePlane


def voxel_normals(voxels: np.ndarray, k: int) -> np.ndarray:
    """(M, 3) float64 unit normals of (M, 3) points from their k nearest neighbours (PCA, Open3D),
    flipped towards the camera at the origin."""
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(voxels, dtype=np.float64)))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=int(k)))
    n = np.asarray(cloud.normals)
    flip = np.einsum("ij,ij->i", n, voxels) > 0  # (0 - p)·n < 0: faces away from the camera
    n[flip] *= -1
    return n


def ransac_plane_early_stop(points: np.ndarray, distance: float, iterations: int, stop_fraction: float,
                            seed: int) -> tuple[np.ndarray, np.ndarray]:
    """RANSAC plane of (N >= 3, 3) points: ``iterations`` 3-point samples, the first reaching
    ``stop_fraction`` inliers wins (the thesis' early stop), else the one with most inliers.

    Returns the oriented (4,) plane and the (N,) bool inlier mask. Deterministic for a seed.
    """
    p = np.asarray(points, dtype=np.float64)
    rng = np.random.default_rng(seed)
    samples = np.array([rng.choice(len(p), 3, replace=False) for _ in range(int(iterations))])
    a, b, c = p[samples[:, 0]], p[samples[:, 1]], p[samples[:, 2]]
    normals = np.cross(b - a, c - a)
    norm = np.linalg.norm(normals, axis=1)
    ok = norm > 1e-12
    normals[ok] /= norm[ok, None]
    d = -np.einsum("ij,ij->i", normals, a)
    counts = np.zeros(len(samples), dtype=np.int64)
    d[~ok] = np.inf  # degenerate samples count no inliers
    need = stop_fraction * len(p)
    for start in range(0, len(samples), 16):  # 16 hypotheses at a time; the first to reach 99% wins
        block = slice(start, start + 16)
        dist = np.abs(p @ normals[block].T + d[block])
        counts[block] = np.count_nonzero(dist <= distance, axis=0)
        if (counts[block] >= need).any():
            counts[start + int(np.argmax(counts[block] >= need)) + 1:] = 0
            break
    best = int(np.argmax(counts))
    plane = orient_plane(np.append(normals[best], d[best]))
    return plane, np.abs(dot3(p, plane[:3]) + plane[3]) <= distance


def find_tables(voxels: np.ndarray, normals: np.ndarray, expected: np.ndarray,
                config: SegmentConfig) -> list[TablePlane]:
    """Table planes among (M, 3) voxels with (M, 3) normals, given the expected (3,) unit table normal."""
    cos_max = math.cos(math.radians(config.table_normal_angle))
    horizontal = np.flatnonzero(dot3(normals, expected) >= cos_max)
    tables: list[TablePlane] = []
    candidates = euclidean_clusters(voxels[horizontal], config.table_cluster_tolerance,
                                    config.table_min_points)
    for k, cand in enumerate(candidates):
        pts = voxels[horizontal[cand]]
        plane, inliers = ransac_plane_early_stop(pts, config.plane_distance, config.table_ransac_iterations,
                                                 config.table_ransac_stop, config.seed + k)
        if inliers.sum() < config.table_min_points:
            continue
        if plane[:3] @ expected < cos_max:  # a slanted candidate is not a table
            continue
        uv = plane_coordinates(pts[inliers], plane).astype(np.float32)
        (_, _), (wa, wb), _ = cv2.minAreaRect(uv.reshape(-1, 1, 2))
        if min(wa, wb) < config.table_min_width:
            continue
        hull = convex_hull_on_plane(project_to_plane(pts[inliers], plane), plane)
        tables.append(TablePlane(coefficients=plane, hull=hull, n_inliers=int(inliers.sum())))
    return tables


def table_of_points(points: np.ndarray, tables: list[TablePlane], height_min: float,
                    height_max: float) -> np.ndarray:
    """(N,) int: index of the table each point stands over (height in range, inside its hull); over
    several, the one nearest below it; -1 for none."""
    owner = np.full(len(points), -1, dtype=np.int64)
    best = np.full(len(points), np.inf)
    for t, table in enumerate(tables):
        h = dot3(np.asarray(points, dtype=np.float64), table.coefficients[:3]) + table.coefficients[3]
        cand = np.flatnonzero((h >= height_min) & (h <= height_max) & (h < best))
        if len(cand) == 0 or len(table.hull) < 3:
            continue
        inside = points_in_hull_2d(plane_coordinates(points[cand], table.coefficients),
                                   plane_coordinates(table.hull, table.coefficients))
        cand = cand[inside]
        owner[cand] = t
        best[cand] = h[cand]
    return owner


def segment_tables(frame: Frame, config: SegmentConfig) -> Segmentation:
    """Segment one frame with the thesis' table detector (several tables; objects by 2-D clustering)."""
    clock = StageClock()
    work = workspace_indices(frame, config)
    clock.lap("passthrough")
    if len(work) < 10:
        return Segmentation([], [], clock.done(), "tables")
    voxels = voxel_centroids(frame.points[work], config.table_voxel_leaf)
    clock.lap("voxel")
    if len(voxels) < max(10, config.table_normal_neighbours):
        return Segmentation([], [], clock.done(), "tables")
    normals = voxel_normals(voxels, config.table_normal_neighbours)
    clock.lap("normals")
    if config.table_normal is not None:
        expected = np.asarray(config.table_normal, dtype=np.float64)
        expected /= np.linalg.norm(expected)
    else:
        dominant, _ = ransac_plane(voxels, config.plane_distance, config.plane_iterations, config.seed,
                                   probability=config.plane_probability)
        expected = dominant[:3]
    tables = find_tables(voxels, normals, expected, config)
    clock.lap("tables")
    if not tables:
        return Segmentation([], [], clock.done(), "tables")
    owner = table_of_points(voxels, tables, config.height_min, config.object_max_distance)
    groups_vox: list[np.ndarray] = []
    table_of: list[int] = []
    for t, table in enumerate(tables):
        above = np.flatnonzero(owner == t)
        if len(above) == 0:
            continue
        uv = plane_coordinates(voxels[above], table.coefficients)
        h = dot3(voxels[above], table.coefficients[:3]) + table.coefficients[3]
        for cl in euclidean_clusters(uv, config.object_cluster_tolerance, config.table_min_points):
            if h[cl].max() >= config.object_min_height:
                groups_vox.append(above[cl])
                table_of.append(t)
    clock.lap("cluster")
    groups = fullres_groups_multi(frame, work, voxels, groups_vox, table_of, tables, config)
    keep = [i for i, g in enumerate(groups) if len(g)]
    clock.lap("fullres")
    objects = make_objects(frame, [groups[i] for i in keep], tables, [table_of[i] for i in keep])
    clock.lap("objects")
    return Segmentation(tables, objects, clock.done(), "tables")


def fullres_groups_multi(frame: Frame, work: np.ndarray, voxels: np.ndarray, groups_vox: list[np.ndarray],
                         table_of: list[int], tables: list[TablePlane],
                         config: SegmentConfig) -> list[np.ndarray]:
    """Full-resolution members: work points over a table join the object of the nearest clustered voxel
    within one voxel diagonal (the voxel's own points are within it)."""
    if not groups_vox:
        return []
    owner = table_of_points(frame.points[work], tables, config.height_min, config.object_max_distance)
    cand = work[owner >= 0]
    members = np.concatenate(groups_vox)
    gid = np.concatenate([np.full(len(g), k) for k, g in enumerate(groups_vox)])
    reach = config.table_voxel_leaf * math.sqrt(3)
    dist, nearest = cKDTree(voxels[members]).query(frame.points[cand], k=1, distance_upper_bound=reach)
    ok = np.isfinite(dist)
    cand, g = cand[ok], gid[nearest[ok]]
    return [cand[g == k] for k in range(len(groups_vox))]
