"""Method "auto": table removal, then region growing on the organised pixel grid, then re-joining pieces.

kinrec's own segmenter for organised frames (mOSD, Kinect), built from the ideas of PCL's organised
connected-component segmentation (depth-continuity edges between 4-neighbours) and LCCP (cut only at
concave boundaries; convex ones hold an object together):

1. Table: RANSAC on a sub-grid of pixels, refitted to its inliers; their convex hull. The largest plane
   that can be a support (its normal tilted towards the image's top, so never a wall facing the camera)
   wins (``support_plane``; a floor meeting that plane at a right angle and facing up more takes over,
   and when a wall seen from above fills the frame, smaller planes are tried: a shelf bin's floor seen
   through its opening). Further supports beside it (another table at another height): parallel
   planes holding as large a share of the points, whose hulls do not overlap (``further_supports``);
   every pixel is then measured from the table under it. A table that is not flat (a warped top, a
   sensor's depth distortion lifting the far end out of the plane's band) is followed by a quadric
   height field refitted to its points (``table_warp``), and heights are measured from that.
2. Foreground: pixels 1-50 cm above a table, inside its hull (the polygonal prism).
3. Creases: a pixel is a concave crease when its inverse depth lies behind the chord of its neighbours
   ``crease_offset_px`` away (in any of 4 directions) by more than a ``crease_angle`` bend would put it.
   In inverse depth w = 1/z a plane is linear in (u, v), so the three-point second difference is exactly
   zero on planes and its sign tells concave (> 0) from convex.
4. Pieces: connected components of the non-crease foreground pixels, 4-neighbours joined unless their
   depths jump by more than ``depth_jump`` x z (scipy.sparse.csgraph). A piece that is two single-coloured
   surfaces meeting without a depth cue (two boxes of one height side by side) is split in two by a
   2-means of its colours (``split_by_colour``). A piece hugging the table hull's edge (a shelf bin's
   side, a tote's rim standing there: ``hugs_hull_edge``) is a wall, and joins nothing.
5. Re-joining (union-find over pieces), each rule a physical reason for one object in two pieces; the
   seam and occluder rules only for pieces of matching colours (hue histogram intersection, as in
   Swain and Ballard's colour indexing), since touching objects of one height meet at seams too:
   - handle: pieces within ``join_distance`` in 3-D with level tops (a mug's handle), or a floating piece
     no bigger than a handle within ``attach_distance`` of a piece whose height range holds it (a
     bottle's handle);
   - occluder: level-topped pieces with a nearer surface (or no depth) over the image gap between them;
   - container: a piece next to a nearer outer wall whose footprint is a circle arc curving away from
     the camera, and lying within that circle (the inside of a bowl, pot or mug seen over its rim);
   - nested: a piece whose footprint lies inside another's and whose top is not above it (the bottom of
     a bowl); a stacked object is inside the footprint too, but above the top.
6. Crease pixels and debris join the nearest object within a few pixels, and so does the band just
   below ``height_min`` at an object's foot (its base), both only across continuous depth; objects
   smaller than ``object_min_area`` (m^2 of visible surface) are dropped, and so are objects hugging
   their own table's edge (a wall at a further support's edge).
"""

from __future__ import annotations

import math
from functools import cached_property

import cv2
import numpy as np
from scipy.ndimage import find_objects
from scipy.spatial import ConvexHull, QhullError, cKDTree

from kinrec.frame import KINECT_FX, Frame
from kinrec.segment.config import SegmentConfig
from kinrec.segment.geometry import (
    convex_hull_on_plane,
    dot3,
    euclidean_clusters,
    hull_candidates,
    hull_equations,
    make_objects,
    plane_coordinates,
    plane_uv,
    points_in_hull_2d,
    project_to_plane,
    ransac_plane,
)
from kinrec.segment.timing import StageClock
from kinrec.segment.types import Segmentation, TablePlane


def in_work_space(points: np.ndarray, config: SegmentConfig) -> np.ndarray:
    """(N,) bool: z_min <= z <= z_max (a NaN z fails both tests; mOSD and OpenNI mark no-depth in z)."""
    z = points[:, 2]
    with np.errstate(invalid="ignore"):
        return (z >= config.z_min) & (z <= config.z_max)


def table_from_grid(frame: Frame, config: SegmentConfig,
                    work: np.ndarray | None = None) -> tuple[list[TablePlane], list[np.ndarray]]:
    """The supports of an organised frame by RANSAC on every ``plane_subsample``-th pixel both ways: the
    first (``support_plane``) and any further ones (``further_supports``).

    Each plane is refitted (least squares) to its sub-grid inliers, which are also its hull's points.
    work: (N,) bool ``in_work_space`` of the frame's points, if already known. Returns the tables
    (``n_inliers`` counted at full resolution) and, per table, the (N,) float32 height of every frame
    point above it (NaN for non-finite points).
    """
    h, w = frame.shape
    step = max(1, int(config.plane_subsample))
    pts = frame.points
    grid = pts.reshape(h, w, 3)[::step, ::step].reshape(-1, 3)
    sub = grid[in_work_space(grid, config) & np.isfinite(grid[:, 0]) & np.isfinite(grid[:, 1])]
    if work is None:
        work = in_work_space(pts, config)
    if len(sub) < 100:  # tiny frames: use every point
        sub = pts[work & np.isfinite(pts).all(axis=1)]
    if len(sub) < 3:
        raise ValueError("no plane in an empty work space")
    first = support_plane(sub, config)
    tables, heights = [], []
    for plane, inliers in [first, *further_supports(sub, *first, config)]:
        height = dot3(pts, plane[:3]) + np.float32(plane[3])  # NaN propagates
        warp = table_warp(sub, plane, inliers, config)
        if warp is not None:
            height = _unwarped_height(pts, height, plane, warp, work)
        with np.errstate(invalid="ignore"):
            on_plane = (np.abs(height) <= config.plane_distance) & work
        n_inliers = int(np.count_nonzero(on_plane))
        hull = convex_hull_on_plane(project_to_plane(sub[inliers], plane), plane)
        tables.append(TablePlane(coefficients=plane, hull=hull, n_inliers=n_inliers))
        heights.append(height)
    return tables, heights


def _quadric_terms(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(N, 6) float64 [1, u, v, u^2, u v, v^2] of (N,) plane coordinates (metres, centred by the caller)."""
    return np.stack([np.ones_like(u), u, v, u * u, u * v, v * v], axis=1)


def table_warp(points: np.ndarray, plane: np.ndarray, inliers: np.ndarray,
               config: SegmentConfig) -> tuple[np.ndarray, np.ndarray] | None:
    """The table's surface as a quadric over its plane, where it is not flat: a warped top, or a depth
    distortion growing with distance (both smooth, so a second-order height field over the plane's
    (u, v) holds them), or None when the table is flat to within ``table_warp_min``.

    points: (N, 3) the sampled points the plane was found in; inliers: (N,) bool its inliers. The
    height offset h = q(u, v) is fitted (least squares) to the inliers, then again to the points within
    ``plane_distance`` of the fitted surface, ``table_warp_rounds`` times, so that a top rising out of
    the plane's band is followed as far as it stays smooth. Returns ((6,) coefficients of
    ``_quadric_terms`` of (u, v) minus the (2,) centre, the centre), for ``_unwarped_height``.
    """
    if config.table_warp_rounds <= 0 or inliers.sum() < 50:
        return None
    p = np.asarray(points, dtype=np.float64)
    height = dot3(p, plane[:3]) + plane[3]
    u, v = plane_uv(p, plane)
    centre = np.array([u[inliers].mean(), v[inliers].mean()])
    terms = _quadric_terms(u - centre[0], v - centre[1])
    band = inliers
    coef = np.zeros(6)
    for _ in range(int(config.table_warp_rounds)):
        a = terms[band]
        try:  # least squares by the normal equations (6 x 6; the centred terms are well conditioned)
            coef = np.linalg.solve(a.T @ a, a.T @ height[band])
        except np.linalg.LinAlgError:
            return None
        with np.errstate(invalid="ignore"):
            grown = np.abs(height - terms @ coef) <= config.plane_distance
        if grown.sum() < 50 or np.array_equal(grown, band):
            break
        band = grown
    offset = terms[band] @ coef
    if np.abs(offset).max() <= config.table_warp_min:
        return None
    return coef, centre


def _unwarped_height(points: np.ndarray, height: np.ndarray, plane: np.ndarray,
                     warp: tuple[np.ndarray, np.ndarray], work: np.ndarray) -> np.ndarray:
    """(N,) float32 heights of the frame's points above the warped table surface (``table_warp``) instead
    of its plane, for the work-space points (the others keep their plane heights)."""
    coef, centre = warp
    with np.errstate(invalid="ignore"):
        idx = np.flatnonzero(work & (np.abs(height) <= 1.0))  # NaN fails: no depth keeps NaN
    u, v = plane_uv(np.take(points, idx, axis=0), plane)
    u -= centre[0]
    v -= centre[1]
    c0, c1, c2, c3, c4, c5 = (float(c) for c in coef)
    offset = c0 + u * (c1 + c3 * u + c4 * v) + v * (c2 + c5 * v)  # the quadric, without its (N, 6) terms
    out = height.copy()
    out[idx] = (height[idx] - offset).astype(np.float32)
    return out


def _up_direction(config: SegmentConfig) -> tuple[np.ndarray, float]:
    """(unit (3,) direction, least cosine) a support's normal must lie within (``support_plane``)."""
    if config.table_normal is not None:
        up = np.asarray(config.table_normal, dtype=np.float64)
        return up / np.linalg.norm(up), math.cos(math.radians(config.table_normal_angle))
    return np.array([0.0, -1.0, 0.0]), math.sin(math.radians(config.support_min_tilt))


def support_plane(points: np.ndarray, config: SegmentConfig) -> tuple[np.ndarray, np.ndarray]:
    """The plane objects stand on among (N, 3) points: the largest RANSAC plane that can be a support.

    A support (table top, shelf or bin floor) faces up, and a camera held level or tilted down sees an
    upward normal point towards the image's top (-y) by at least ``support_min_tilt``; a wall facing the
    camera points along the optical axis, or towards the image's bottom once the camera tilts down.
    Up to ``support_candidates`` planes are taken out one after the other (each of at least
    ``support_min_share`` of the points); the first that can be a support wins, with two exceptions:

    - when it tilts up by less than 45 degrees (a wall of a rolled camera can pass the test, and a wall
      always tilts less than the floor it stands on when the floor tilts less than 45), a later plane
      that tilts up more *and* is at least 45 degrees from it (a floor meets a wall at a right angle; a
      floor parallel to the table under it is not one) is the support instead;
    - while none passes and the dominant plane tilts towards the image's bottom by
      ``support_min_tilt`` or more (a wall seen from a camera tilted down), smaller planes, down to
      ``support_fallback_share`` of the points, and up to twice as many are tried (a shelf bin's
      floor, seen through the bin's opening, is a small part of a frame that the shelf's front face
      fills).

    Else the dominant plane (a camera looking straight down at a tote: its floor faces the camera, and
    a side wall facing up in the image is never taken for it). With ``table_normal``
    given, a support must lie within ``table_normal_angle`` of it instead, and the first such wins.
    Returns the oriented (4,) plane and the (N,) bool inlier mask.
    """
    up, min_cos = _up_direction(config)
    steep = math.sin(math.radians(45.0))
    left = np.arange(len(points))
    first = chosen = None
    normal_tries = max(1, int(config.support_candidates))
    for k in range(2 * normal_tries):
        # A dominant plane tilting towards the image's bottom is a wall seen from above (a shelf's
        # front face): only then, while no plane has passed, are smaller planes looked for.
        small = (chosen is None and first is not None and config.table_normal is None
                 and float(first[0][:3] @ up) <= -min_cos)
        share = config.support_fallback_share if small else config.support_min_share
        if (k >= normal_tries and not small) or len(left) < max(3, share * len(points)):
            break
        plane, inl = ransac_plane(points[left], config.plane_distance, config.plane_iterations,
                                  config.seed + k, probability=config.plane_probability)
        if k > 0 and inl.sum() < share * len(points):
            break
        inliers = np.zeros(len(points), dtype=bool)
        inliers[left[inl]] = True
        if first is None:
            first = (plane, inliers)
        tilt = float(plane[:3] @ up)
        if tilt >= min_cos:
            if chosen is None:
                if config.table_normal is not None or tilt >= steep:
                    return plane, inliers
                chosen = (plane, inliers)
            elif tilt > float(chosen[0][:3] @ up) and abs(float(plane[:3] @ chosen[0][:3])) <= steep:
                return plane, inliers
        if chosen is not None and k + 1 >= normal_tries:
            break
        left = left[~inl]
    return chosen if chosen is not None else first


def further_supports(points: np.ndarray, first: np.ndarray, first_inliers: np.ndarray,
                     config: SegmentConfig) -> list[tuple[np.ndarray, np.ndarray]]:
    """Supports besides the first among (N, 3) points (a second table, a lower or higher shelf board):
    up to ``max_tables`` - 1 more, each a plane parallel to within the support test (``_up_direction``),
    from ``support_min_step`` to ``support_max_step`` above or below the first (not a large flat
    object's top, not the floor), that holds at least
    ``support_min_share`` of the points in one patch and whose hull does not overlap the hull of any
    support found before (both in the first plane's coordinates: an object lies over a table's hull; a
    second table lies beside it).

    The points outside the first support's hull are binned by their height above it in slabs of
    ``plane_distance``: a parallel support is a slab (with its neighbours) holding that share, so no
    RANSAC runs on frames that have none (a wall or an object face spreads over many slabs). The
    fullest slab's points are then fitted by RANSAC (seeded) and refitted, as the first support.
    Returns the oriented (4,) planes and their (N,) bool inlier masks, in the order found.
    """
    found: list[tuple[np.ndarray, np.ndarray]] = []
    if config.max_tables < 2 or len(points) < 3:
        return found
    need = config.support_min_share * len(points)
    up, min_cos = _up_direction(config)
    p = np.asarray(points, dtype=np.float64)
    height = dot3(p, first[:3]) + first[3]
    slab = float(config.plane_distance)
    with np.errstate(invalid="ignore"):
        step = np.abs(height)
        free = ~first_inliers & (step <= config.support_max_step) & (step >= config.support_min_step)
    uv: tuple[np.ndarray, np.ndarray] | None = None  # plane coordinates, once a slab is full enough
    hulls: list[np.ndarray] = []
    for k in range(1, int(config.max_tables) * 2):
        if len(found) + 1 >= config.max_tables:
            break
        cand = np.flatnonzero(free)
        if len(cand) == 0 or len(cand) < need:
            break
        bins = np.floor(height[cand] / slab).astype(np.int64)
        counts = np.bincount(bins - bins.min())
        window = counts + np.r_[0, counts[:-1]] + np.r_[counts[1:], 0]  # a slab and its two neighbours
        best = int(np.argmax(window))
        if window[best] < need:
            break
        if uv is None:  # the points over or under the first support's hull are not free after all
            uv = plane_uv(p, first)
            keep = _largest_patch(uv, np.flatnonzero(first_inliers), config)
            hulls.append(hull_candidates(np.stack((uv[0][keep], uv[1][keep]), axis=1)))
            try:
                first_hull = ConvexHull(hulls[0])
                free &= ~points_in_hull_2d(uv, first_hull.points[first_hull.vertices], first_hull.equations)
            except (QhullError, ValueError):
                pass  # a degenerate first support: every other point stays free
            continue
        centre = (best + bins.min() + 0.5) * slab
        in_slab = cand[np.abs(height[cand] - centre) <= 1.5 * slab]
        plane, _ = ransac_plane(p[in_slab], config.plane_distance, config.plane_iterations, config.seed + k,
                                probability=config.plane_probability)
        inliers = free & (np.abs(dot3(p, plane[:3]) + plane[3]) <= config.plane_distance)
        free[in_slab] = False  # tried: the next round looks at other slabs
        if plane[:3] @ up < min_cos or inliers.sum() < need:
            continue
        keep = _largest_patch(uv, np.flatnonzero(inliers), config)
        inliers = np.zeros(len(p), dtype=bool)
        inliers[keep] = True
        if inliers.sum() < need:
            continue
        hull = hull_candidates(np.stack((uv[0][keep], uv[1][keep]), axis=1))
        if any(_hulls_overlap(hull, other) for other in hulls):
            continue
        found.append((plane, inliers))
        hulls.append(hull)
        free &= ~inliers
    return found


def _largest_patch(uv: tuple[np.ndarray, np.ndarray], idx: np.ndarray, config: SegmentConfig) -> np.ndarray:
    """The points of ``idx`` (ascending) in their largest cluster (``table_cluster_tolerance``) in the
    plane coordinates ``uv``: a support is one patch, and points of a wall or an object that happen to
    lie at its height are not part of it."""
    clusters = euclidean_clusters(np.stack((uv[0][idx], uv[1][idx]), axis=1), config.table_cluster_tolerance)
    return idx[clusters[0]] if clusters else idx


def _hulls_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Do the convex hulls of two (N, 2) point sets overlap by more than 1 cm^2 (OpenCV's convex
    polygon intersection)?"""
    ha = cv2.convexHull(a.astype(np.float32).reshape(-1, 1, 2))
    hb = cv2.convexHull(b.astype(np.float32).reshape(-1, 1, 2))
    area, _ = cv2.intersectConvexConvex(ha, hb)
    return area > 1e-4


def foreground_mask(frame: Frame, height: np.ndarray, table: TablePlane, config: SegmentConfig,
                    work: np.ndarray | None = None, low: float | None = None) -> np.ndarray:
    """(H, W) bool: work-space pixels inside the table's prism (height_min..height_max over the hull).

    height: (N,) float32 heights above the table; work: (N,) bool work-space mask, if already known;
    low: the prism's floor instead of ``height_min``."""
    if work is None:
        work = in_work_space(frame.points, config)
    floor = config.height_min if low is None else low
    with np.errstate(invalid="ignore"):
        cand = np.flatnonzero((height >= floor) & (height <= config.height_max) & work)
    if len(table.hull) >= 3 and len(cand):
        hull_uv = plane_coordinates(table.hull, table.coefficients)
        eq = hull_equations(hull_uv)
        if eq is not None and config.hull_margin > 0:
            eq = eq - np.array([0.0, 0.0, config.hull_margin])  # unit facet normals: each facet moves out
        inside = points_in_hull_2d(plane_uv(np.take(frame.points, cand, axis=0), table.coefficients), hull_uv, eq)
        cand = cand[inside]
    mask = np.zeros(len(frame.points), dtype=bool)
    mask[cand] = True
    return mask.reshape(frame.shape)


def heights_over_tables(frame: Frame, tables: list[TablePlane], heights: list[np.ndarray],
                        config: SegmentConfig, work: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """Each point's height above the table under it: (N,) float32 heights above the first table, except
    over a further table's hull (from just below its top, -``plane_distance``, to ``height_max``), where
    they are above that one; and the (N,) int8 table index of every point (None with one table).
    Where two tables' prisms meet, the first found keeps the point."""
    if len(tables) == 1:
        return heights[0], None
    height = heights[0].copy()
    table_of = np.zeros(len(height), dtype=np.int8)
    claimed = foreground_mask(frame, heights[0], tables[0], config, work, -config.plane_distance).ravel()
    for t in range(1, len(tables)):
        over = foreground_mask(frame, heights[t], tables[t], config, work, -config.plane_distance).ravel()
        over &= ~claimed
        height[over] = heights[t][over]
        table_of[over] = t
        claimed |= over
    return height, table_of


def smoothed_inverse_depth(z: np.ndarray, valid: np.ndarray, size: int) -> np.ndarray:
    """(H, W) float32 inverse depth averaged over the valid pixels of a size x size box (0 where invalid).

    z: (H, W) float32 depth; valid: (H, W) bool. The box average ignores invalid pixels (normalised by the
    count of valid ones), so object borders are not pulled towards the background.
    """
    inv = np.zeros(z.shape, dtype=np.float32)
    np.divide(1.0, z, out=inv, where=valid)
    if size <= 1:
        return inv
    num = cv2.boxFilter(inv, -1, (size, size), normalize=False, borderType=cv2.BORDER_CONSTANT)
    den = cv2.boxFilter(valid.astype(np.float32), -1, (size, size), normalize=False,
                        borderType=cv2.BORDER_CONSTANT)
    out = np.zeros_like(inv)
    np.divide(num, den, out=out, where=valid & (den > 0))
    return out


def concave_creases(inv_depth: np.ndarray, valid: np.ndarray, offset: int, angle_deg: float,
                    fx: float) -> np.ndarray:
    """(H, W) bool: pixels where the surface bends concavely (seen from the camera) beyond ``angle_deg``.

    inv_depth: (H, W) float32 (smoothed) 1/z; valid: (H, W) bool. For each of the directions (1,0), (0,1),
    (1,1), (1,-1) the probe compares w(c) with the mean of w(c - s d) and w(c + s d), s = ``offset``: the
    chord of a surface bent by an angle phi passes tan(phi/2) * L in front of the crease (L = s z / f the
    probe's arm), i.e. tan(phi/2) * s / (f z) in inverse depth.
    """
    s = int(offset)
    h, w = inv_depth.shape
    # Pad by s so that every pixel has both probe ends (outside the image they are invalid).
    inv = np.zeros((h + 2 * s, w + 2 * s), dtype=inv_depth.dtype)
    inv[s:s + h, s:s + w] = inv_depth
    ok = np.zeros(inv.shape, dtype=bool)
    ok[s:s + h, s:s + w] = valid
    thresh = np.float32(math.tan(math.radians(angle_deg) / 2) * s / fx) * inv_depth  # = tan*s/(f z)
    crease = np.zeros((h, w), dtype=bool)
    d2 = np.empty_like(inv_depth)  # scratch: the same float32 steps as 0.5 * (a + b) - w, in place
    bent = np.empty((h, w), dtype=bool)
    for du, dv in ((1, 0), (0, 1), (1, 1), (1, -1)):
        a = (slice(s - dv * s, s - dv * s + h), slice(s - du * s, s - du * s + w))
        b = (slice(s + dv * s, s + dv * s + h), slice(s + du * s, s + du * s + w))
        np.add(inv[a], inv[b], out=d2)
        d2 *= 0.5
        d2 -= inv_depth
        np.greater(d2, thresh, out=bent)
        bent &= ok[a]
        bent &= ok[b]
        crease |= bent
    return crease & valid


def grid_components(nodes: np.ndarray, z: np.ndarray, jump: float) -> tuple[int, np.ndarray]:
    """Connected components of the 4-neighbour pixel graph with depth-continuity edges.

    nodes: (H, W) bool pixels to label; z: (H, W) float32 depth. Two neighbours are joined when
    |z1 - z2| <= jump * z1. Returns (count, (H, W) int32 labels, -1 off the nodes), the components
    numbered in raster order of their first pixel.

    The graph is drawn on a (2H - 1, 2W - 1) image: pixel (v, u) at (2v, 2u), the edge to its right
    neighbour at (2v, 2u + 1) and to the one below at (2v + 1, 2u), set when the edge exists; OpenCV's
    4-connected labelling of that image is then the graph's components (4x faster than a sparse graph).
    """
    h, w = nodes.shape
    big = np.zeros((2 * h - 1, 2 * w - 1), dtype=np.uint8)
    big[::2, ::2] = nodes
    z = np.ascontiguousarray(z)  # a crop's rows apart: the shifted views below run faster on one block
    with np.errstate(invalid="ignore"):
        # Right neighbours, then those below: |z1 - z2| <= jump z1 between two nodes (in scratch arrays).
        for first, second, edges in (((slice(None), slice(None, -1)), (slice(None), slice(1, None)), big[::2, 1::2]),
                                     ((slice(None, -1), slice(None)), (slice(1, None), slice(None)), big[1::2, ::2])):
            z1 = z[first]
            step = np.subtract(z1, z[second])
            np.abs(step, out=step)
            joined = step <= jump * z1
            joined &= nodes[first]
            joined &= nodes[second]
            edges[...] = joined
    n, lab = cv2.connectedComponents(big, connectivity=4, ltype=cv2.CV_32S)
    return n - 1, lab[::2, ::2] - 1


class _Piece:
    """Statistics of one piece (crop pixels) needed by the re-joining rules (built by ``_pieces``)."""

    def __init__(self, pix: np.ndarray, frame_ix: np.ndarray, heights: np.ndarray, bpx: np.ndarray,
                 bpx_box: tuple[np.ndarray, np.ndarray] | None, boundary_ix: np.ndarray, sub_pts: np.ndarray,
                 uv: np.ndarray, hist: np.ndarray | None, area: float, crop_w: int, frame: Frame) -> None:
        self.pix = pix  # flat crop indices
        self.area = area  # m^2 of visible surface
        self.frame_ix = frame_ix
        self.bottom, self.top = (float(v) for v in percentiles(heights, (2, 98)))
        self.uv = uv  # plane coordinates of the sampled pixels
        self.bpx = bpx  # (B, 2) float64 (u, v) of the boundary pixels
        if bpx_box is not None:  # the box of the boundary pixels
            self.bpx_lo, self.bpx_hi = bpx_box
        self.hist = hist
        # What only some pairs need is computed on first use (rejoin tests few of the pairs).
        self._frame, self._crop_w, self._boundary_ix, self._sub_pts = frame, crop_w, boundary_ix, sub_pts
        self._tree3: cKDTree | None = None
        self._tree_px: cKDTree | None = None

    @cached_property
    def bxyz(self) -> np.ndarray:
        """(B, 3) float64 points of the boundary pixels."""
        return np.take(self._frame.points, self._boundary_ix, axis=0).astype(np.float64)

    @cached_property
    def z(self) -> float:
        """Median depth (m) of the sampled pixels."""
        return float(np.median(self._sub_pts[:, 2]))

    @cached_property
    def centre_px(self) -> np.ndarray:
        """(2,) float64 mean pixel (u, v): exact integer sums over the count (what the float64 means of
        whole numbers give)."""
        row, col = np.divmod(self.pix, self._crop_w)
        return np.array([int(col.sum()), int(row.sum())], dtype=np.float64) / len(self.pix)

    @property
    def tree_px(self) -> cKDTree:
        """kd-tree of the boundary pixels (u, v), built on first use."""
        if self._tree_px is None:
            self._tree_px = cKDTree(self.bpx)
        return self._tree_px

    @property
    def tree3(self) -> cKDTree:
        """kd-tree of the boundary points (3-D), built on first use."""
        if self._tree3 is None:
            self._tree3 = cKDTree(self.bxyz)
        return self._tree3


def _pieces(members: list[np.ndarray], areas: list[float], crop_w: int, to_frame: np.ndarray, frame: Frame,
            table: TablePlane, height: np.ndarray, boundary: np.ndarray) -> list[_Piece]:
    """The ``_Piece`` of each (K,) array of flat crop pixels in ``members``: the per-pixel gathers, the
    plane coordinates, the boundary pixels and their boxes, and the colour histograms of every piece at
    once (the same values as piece by piece; each piece samples every (K // 400)-th of its pixels for the
    coordinates and colours).

    to_frame: (crop pixels,) frame index of each crop pixel; height: (N,) heights above the table;
    boundary: (h, w) bool crop pixels on a piece's boundary."""
    if not members:
        return []
    sizes = np.array([len(m) for m in members])
    ends = np.cumsum(sizes)
    pix_all = np.concatenate(members)
    frame_all = to_frame[pix_all]
    heights_all = height[frame_all]
    boundary_all = boundary.ravel()[pix_all]
    subs = [frame_all[e - n:e][:: max(1, n // 400)] for n, e in zip(sizes.tolist(), ends.tolist())]
    sub_ends = np.cumsum([len(x) for x in subs]).tolist()
    sub_all = np.concatenate(subs)
    pts_all = np.take(frame.points, sub_all, axis=0)
    uv_all = plane_coordinates(pts_all, table.coefficients)
    hists = [None] * len(members)
    if frame.colors is not None:
        bins = _colour_bins(np.take(frame.colors, sub_all, axis=0))
        piece = np.repeat(np.arange(len(members)), np.diff(sub_ends, prepend=0))
        counts = np.bincount(piece * 16 + bins, minlength=16 * len(members)).reshape(-1, 16).astype(np.float64)
        hists = list(counts / counts.sum(axis=1, keepdims=True))  # whole numbers: each row's sum is exact
    # The boundary pixels of every piece, in piece order (piece k's are b_cut[k]:b_cut[k + 1]), as (u, v)
    # in float64 (whole numbers: each box is the same as over the float columns).
    b_pos = np.flatnonzero(boundary_all)
    b_cut = np.concatenate([[0], np.searchsorted(b_pos, ends)]).tolist()
    bv, bu = np.divmod(pix_all[b_pos], crop_w)
    bpx_all = np.stack([bu, bv], axis=1).astype(np.float64)
    b_ix = frame_all[b_pos]
    boxes: list[tuple[np.ndarray, np.ndarray] | None] = [None] * len(members)
    filled = [k for k in range(len(members)) if b_cut[k + 1] > b_cut[k]]
    if filled:
        starts = [b_cut[k] for k in filled]  # each reduction runs to the next filled piece's start
        for k, lo, hi in zip(filled, np.minimum.reduceat(bpx_all, starts, axis=0),
                             np.maximum.reduceat(bpx_all, starts, axis=0)):
            boxes[k] = (lo, hi)
    out = []
    for k, (n, e) in enumerate(zip(sizes.tolist(), ends.tolist())):
        s0, s1 = (sub_ends[k - 1] if k else 0), sub_ends[k]
        b0, b1 = b_cut[k], b_cut[k + 1]
        out.append(_Piece(members[k], frame_all[e - n:e], heights_all[e - n:e], bpx_all[b0:b1], boxes[k],
                          b_ix[b0:b1], pts_all[s0:s1], uv_all[s0:s1], hists[k], float(areas[k]), crop_w, frame))
    return out


def percentiles(values: np.ndarray, q: tuple[float, ...]) -> np.ndarray:
    """``np.percentile(values, q)`` (linear interpolation, float64) of (N >= 1,) real values, the same
    floats by the same steps (virtual index (N - 1) q / 100, one partition, NumPy's two-sided lerp)
    without ``np.percentile``'s generic machinery, which costs more than the partition on a piece."""
    arr = np.asarray(values).ravel()
    n = len(arr)
    if arr.dtype.kind == "f" and n > 1:
        fast = _inner_percentiles(arr, q)
        if fast is not None:
            return fast
    quantiles = np.true_divide(np.asarray(q), 100)
    virtual = (n - 1) * quantiles
    prev = np.floor(virtual)
    nxt = prev + 1
    above = virtual >= n - 1
    prev[above], nxt[above] = -1, -1
    below = virtual < 0
    prev[below], nxt[below] = 0, 0
    prev, nxt = prev.astype(np.intp), nxt.astype(np.intp)
    arr = np.partition(arr, np.unique(np.concatenate(([0, -1], prev, nxt))))
    if arr.dtype.kind == "f" and np.isnan(arr[-1]):
        return np.percentile(values, q)  # NaN sorts last: NumPy's answer is NaN
    a, b = arr[prev], arr[nxt]
    gamma = np.asarray(virtual - prev, dtype=virtual.dtype)
    diff = b - a
    out = np.add(a, diff * gamma)
    np.subtract(b, diff * (1 - gamma), out=out, where=gamma >= 0.5, casting="unsafe", dtype=out.dtype)
    return out


def _inner_percentiles(arr: np.ndarray, q: tuple[float, ...]) -> np.ndarray | None:
    """``percentiles`` of (N >= 2,) float values whose virtual indices all lie strictly inside
    [0, N - 1) (the usual case), with the same float64 steps on Python floats instead of small arrays:
    virtual = (N - 1) (q / 100), gamma = virtual - floor, the difference of the two order statistics in
    the values' dtype, then NumPy's two-sided lerp; None for the other cases."""
    n = len(arr)
    virtual = [(n - 1) * (qq / 100) for qq in q]
    if not all(0 <= v < n - 1 for v in virtual):
        return None
    prev = [math.floor(v) for v in virtual]
    arr = np.partition(arr, sorted({*prev, *(k + 1 for k in prev), n - 1}))
    if math.isnan(arr[n - 1]):
        return None  # NaN sorts last: the general path answers NaN as NumPy does
    out = []
    for v, k in zip(virtual, prev):
        a, b = arr[k], arr[k + 1]
        diff = float(b - a)  # in the values' dtype, as NumPy's b - a
        gamma = v - k
        out.append(float(b) - diff * (1 - gamma) if gamma >= 0.5 else float(a) + diff * gamma)
    return np.array(out, dtype=np.float64)


def colour_histogram(colors: np.ndarray | None) -> np.ndarray | None:
    """(16,) float64 colour histogram summing to 1 of (N, 3) uint8 RGB colours: 12 hue bins for the
    saturated, lit colours, 4 brightness bins for the rest (greys, black, white); None without colours.

    Hue is what stays the same across the faces of one object under one light (Swain and Ballard's
    colour indexing uses such histograms, compared by intersection)."""
    if colors is None or len(colors) == 0:
        return None
    hist = np.bincount(_colour_bins(colors), minlength=16).astype(np.float64)
    return hist / hist.sum()


def _colour_bins(colors: np.ndarray) -> np.ndarray:
    """(N,) int64 ``colour_histogram`` bin (0-15) of each of (N, 3) uint8 RGB colours."""
    hsv = cv2.cvtColor(np.ascontiguousarray(colors, dtype=np.uint8).reshape(-1, 1, 3),
                       cv2.COLOR_RGB2HSV).reshape(-1, 3).astype(np.int64)
    chroma = (hsv[:, 1] >= 64) & (hsv[:, 2] >= 50)
    return np.where(chroma, hsv[:, 0] * 12 // 180, 12 + hsv[:, 2] * 4 // 256)


def colour_similarity(a: np.ndarray | None, b: np.ndarray | None) -> float:
    """Histogram intersection of two ``colour_histogram`` results (1 = same colours; 1 without colour)."""
    if a is None or b is None:
        return 1.0
    return float(np.minimum(a, b).sum())


def outline_share(mask: np.ndarray, region: np.ndarray) -> float:
    """Share of ``region``'s boundary pixels that lie within 2 px of the outer outline of ``mask``
    (its holes filled): ~0.5 and more for a surface beside another, ~0 for a patch inside one.

    mask, region: (H, W) bool, region inside mask.
    """
    k3 = np.ones((3, 3), np.uint8)
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    filled = cv2.drawContours(np.zeros(mask.shape, np.uint8), contours, -1, 1, thickness=cv2.FILLED)
    outline = filled.astype(bool) & ~cv2.erode(filled, k3, borderValue=0).astype(bool)
    near = cv2.dilate(outline.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    edge = region & ~cv2.erode(region.astype(np.uint8), k3, borderValue=0).astype(bool)
    return float((edge & near).sum() / max(edge.sum(), 1))


def split_by_colour(labels: np.ndarray, count: int, colours: np.ndarray, pixel_area: np.ndarray,
                    config: SegmentConfig) -> tuple[int, np.ndarray]:
    """Split pieces that are two differently coloured surfaces meeting without a depth cue (two boxes of
    one height side by side): (count, (H, W) int32 labels), the new pieces numbered from ``count`` on.

    Per piece of at least twice ``object_min_area``: 2-means of its CIELAB colours (OpenCV, seeded, on
    every k-th pixel, ``colour_split_sample`` to twice as many, ``colour_split_attempts`` runs);
    the cluster map is median-filtered (5 px) so that print and texture do not count; the piece is
    split when the largest connected region of each cluster covers at least ``object_min_area`` and
    together they hold ``colour_split_cover`` of the piece, their mean colours are more than
    ``colour_split_distance`` apart (Euclidean, in OpenCV's 8-bit CIELAB: L* scaled to 0-255, a* and b*
    offset by 128), and their hue histograms intersect less than
    ``colour_similarity``, and each region runs along the piece's outline (``outline_share`` at least
    ``colour_split_outline``: a print band inside one face does not). A textured box breaks into many
    small regions, two boxes into two big ones.
    """
    colours = np.asarray(colours, dtype=np.uint8)
    if colours.strides[-1] != 1:
        colours = np.ascontiguousarray(colours)
    # One 3-byte item per pixel: a masked gather of whole pixels is several times faster than of bytes.
    items = colours.view(np.dtype((np.void, 3)))[..., 0]
    lab1 = labels + 1  # >= 0
    area = np.bincount(lab1.ravel(), weights=pixel_area.ravel(), minlength=count + 1)[1:]
    out = labels.copy()
    new = count
    boxes = find_objects(lab1)  # the pixel box of each piece (label + 1 >= 1)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 20, 1.0)
    for lab in np.flatnonzero(area >= 2 * config.object_min_area):
        box = boxes[lab]  # find_objects lists value k at k - 1: piece lab has value lab + 1
        r0, r1, c0, c1 = box[0].start, box[0].stop, box[1].start, box[1].stop
        mask = labels[r0:r1, c0:c1] == lab
        rgb_pix = items[r0:r1, c0:c1][mask].view(np.uint8).reshape(-1, 3)
        # 2-means on every step-th of the piece's pixels in raster order (seeded), in CIELAB (OpenCV
        # converts each pixel on its own: the sample's values are those of the whole image's).
        cv2.setRNGSeed(int(config.seed))
        sample = _lab(rgb_pix[:: max(1, len(rgb_pix) // int(config.colour_split_sample))])
        _, _, centres = cv2.kmeans(sample, 2, None, criteria, int(config.colour_split_attempts),
                                   cv2.KMEANS_PP_CENTERS)
        if np.linalg.norm(centres[0] - centres[1]) <= config.colour_split_distance:
            continue
        pix = _lab(rgb_pix)  # then every pixel to its nearer centre
        assign = (_square_distance(pix, centres[1]) < _square_distance(pix, centres[0])).astype(np.uint8)
        cluster = np.zeros(mask.shape, dtype=np.uint8)
        cluster[mask] = assign + 1
        cluster = cv2.medianBlur(cluster, 5)
        cluster[~mask] = 0
        parea = pixel_area[r0:r1, c0:c1]
        regions = []
        for k in (1, 2):
            n_cc, cc = cv2.connectedComponents((cluster == k).astype(np.uint8), connectivity=4)
            if n_cc < 2:
                break
            sizes = np.bincount(cc.ravel(), weights=parea.ravel(), minlength=n_cc)[1:]
            regions.append(cc == 1 + int(np.argmax(sizes)))
        if len(regions) < 2:
            continue
        ra = [float(parea[r].sum()) for r in regions]
        if min(ra) < config.object_min_area or sum(ra) < config.colour_split_cover * area[lab]:
            continue
        # The two regions' colour histograms from the bins of the piece's pixels, converted once (each
        # pixel's bin is its own: the same counts as converting each region's pixels).
        bins = np.zeros(mask.shape, dtype=np.int64)
        bins[mask] = _colour_bins(rgb_pix)
        hists = [np.bincount(bins[r], minlength=16).astype(np.float64) for r in regions]
        if colour_similarity(*(h / h.sum() for h in hists)) >= config.colour_similarity:
            continue
        if min(outline_share(mask, r) for r in regions) < config.colour_split_outline:
            continue  # one colour lies inside the other (a print on a face), not beside it
        sub = out[r0:r1, c0:c1]
        sub[mask & ~regions[0] & ~regions[1]] = -1  # mixed border pixels: filled from the nearest later
        sub[regions[1]] = new
        new += 1
    return new, out


def _lab(rgb: np.ndarray) -> np.ndarray:
    """(N, 3) float32 OpenCV 8-bit CIELAB of (N, 3) uint8 RGB colours."""
    lab = cv2.cvtColor(np.ascontiguousarray(rgb).reshape(-1, 1, 3), cv2.COLOR_RGB2LAB)
    return lab.reshape(-1, 3).astype(np.float32)


def _square_distance(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """(N,) float32 squared distances of (N, 3) float32 points to a (3,) float32 centre: the floats of
    ``((points - centre) ** 2).sum(axis=1)`` (the three squares added left to right), column by column
    (a reduction over a 3-long axis costs several times more)."""
    out = np.subtract(points[:, 0], centre[0])
    out *= out
    for k in (1, 2):
        d = np.subtract(points[:, k], centre[k])
        d *= d
        out += d
    return out


def circle_fit(uv: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Algebraic (Kasa) least-squares circle through (N, 2) points: centre, radius, median |residual|."""
    a = np.column_stack([2 * uv, np.ones(len(uv))])
    sol, *_ = np.linalg.lstsq(a, (uv ** 2).sum(axis=1), rcond=None)
    centre = sol[:2]
    r2 = sol[2] + centre @ centre
    if r2 <= 0:
        return centre, 0.0, math.inf
    r = math.sqrt(r2)
    return centre, r, float(np.median(np.abs(np.linalg.norm(uv - centre, axis=1) - r)))


def _inside_container(inner: _Piece, outer: _Piece, config: SegmentConfig) -> bool:
    """Is ``inner`` (the farther piece) inside the container whose outer wall is ``outer``?

    The outer wall of a bowl, pot or mug has a footprint (on the table) on a circle that curves away from
    the camera (whose footprint is the plane origin); the inside seen over the rim lies within that circle.
    """
    if len(outer.uv) < 10:
        return False
    centre, r, resid = circle_fit(outer.uv)
    if not (0 < r <= config.container_max_radius and resid <= config.container_fit_tolerance * r):
        return False
    if np.linalg.norm(centre) <= np.median(np.linalg.norm(outer.uv, axis=1)):
        return False  # concave towards the camera: not an outer wall
    return bool(np.median(np.linalg.norm(inner.uv - centre, axis=1)) <= r + config.join_top_tolerance)


def _hangs_on(small: _Piece, big: _Piece, config: SegmentConfig) -> bool:
    """Is ``small`` an attached part of ``big`` (a handle, a spout)? It is no bigger than a handle, it
    floats (its lowest point is well above the table, so it stands on nothing), its height range lies
    within ``big``'s, and it is within ``attach_distance`` of it in 3-D. (An object stacked on others
    floats too, but is bigger than a handle.)"""
    tol = config.join_top_tolerance
    if small.area > config.handle_max_area:
        return False
    if small.bottom < config.float_height or small.bottom < big.bottom or small.top > big.top + tol:
        return False
    gaps = big.tree3.query(small.bxyz, k=1, distance_upper_bound=config.attach_distance)[0]
    return bool(gaps.min() <= config.attach_distance)


def _occluded_gap(a: np.ndarray, b: np.ndarray, z: np.ndarray, fg: np.ndarray, owner: np.ndarray,
                  pair: tuple[int, int], z_near: float, config: SegmentConfig) -> float:
    """Fraction of the image line a -> b ((u, v) points) between the two pieces of ``pair`` that is
    hidden: foreground nearer than ``z_near`` by ``occluder_margin``, or without depth.

    owner: (H, W) int piece index per pixel (-1 none). Pixels of the pair and foreground pixels of no
    piece that are not nearer (the pieces' own crease bands) are left out of the fraction.
    """
    n = int(max(abs(a[0] - b[0]), abs(a[1] - b[1])))
    if n < 2:
        return 0.0
    t = np.arange(n + 1, dtype=np.float64) * (1.0 / n)  # np.linspace(0, 1, n + 1)'s floats, by its steps
    t[-1] = 1.0
    us = np.rint(a[0] + t * (b[0] - a[0])).astype(int)
    vs = np.rint(a[1] + t * (b[1] - a[1])).astype(int)
    own, zz, f = owner[vs, us], z[vs, us], fg[vs, us]
    with np.errstate(invalid="ignore"):
        nearer = f & (zz < z_near - config.occluder_margin)
    hidden = ~np.isfinite(zz) | nearer
    counted = (own != pair[0]) & (own != pair[1]) & ~(f & (own < 0) & ~nearer)
    n_counted = np.count_nonzero(counted)
    if n_counted < 2:
        return 0.0
    # The mean of the counted 0/1 values: two whole numbers' quotient, as np.mean gives it.
    return np.count_nonzero(hidden & counted) / n_counted


def _box_gap(a: _Piece, b: _Piece) -> float:
    """Pixel gap between the boundary boxes of two pieces (0 when they overlap): a lower bound of the gap
    between their pixels."""
    lo_a, hi_a, lo_b, hi_b = a.bpx_lo, a.bpx_hi, b.bpx_lo, b.bpx_hi
    gap = np.maximum(0.0, np.maximum(lo_a - hi_b, lo_b - hi_a))
    return float(math.hypot(gap[0], gap[1]))


def _closest_boundary_pixels(a: _Piece, b: _Piece) -> tuple[int, int, float]:
    """(index into ``a.bpx``, index into ``b.bpx``, pixel distance) of the closest pair of boundary pixels:
    the first of ``b``'s nearest to ``a`` and its nearest in ``a`` (kd-tree), as if every pixel of ``b``
    were queried.

    Only the pixels of ``b`` that can be that near are queried: a pixel's distance to ``a``'s box is a
    lower bound of its distance to ``a``, and the pixel nearest the box gives an upper bound of the
    closest distance; the pixels left out are farther than the closest pair, so the first minimum is
    the same."""
    gap = np.maximum(0.0, np.maximum(a.bpx_lo - b.bpx, b.bpx - a.bpx_hi))
    lower = np.sqrt((gap ** 2).sum(axis=1))
    first = int(np.argmin(lower))
    upper = a.tree_px.query(b.bpx[first], k=1)[0]
    cand = np.flatnonzero(lower <= upper + 1e-6)  # a margin for the rounding of either square root
    dist, near = a.tree_px.query(b.bpx[cand], k=1)
    k = int(np.argmin(dist))
    return int(near[k]), int(cand[k]), float(dist[k])


def _candidate_pairs(pieces: list[_Piece], config: SegmentConfig) -> list[tuple[int, int]]:
    """The pairs (i < j, in the order of the loops over i then j) that a re-joining rule could join: both
    with boundary pixels, and either with tops not level and the smaller piece passing ``_hangs_on``'s
    size and height tests, or with level tops and alike colours or boxes within ``join_gap_px``. The
    tests on arrays of all pairs at once, with margins (colour, gap) so that no pair the rules would
    join is left out; ``rejoin`` tests each pair left as before."""
    n = len(pieces)
    has_boundary = np.array([len(p.bpx) > 0 for p in pieces])
    top = np.array([p.top for p in pieces])
    bottom = np.array([p.bottom for p in pieces])
    area = np.array([p.area for p in pieces])
    size = np.array([len(p.pix) for p in pieces])
    tol = config.join_top_tolerance
    level = np.abs(top[:, None] - top[None, :]) <= tol
    # _hangs_on(small, big): small is i when it has fewer pixels than j, else j.
    i_small = size[:, None] < size[None, :]
    s_area, s_bottom, s_top = (np.where(i_small, v[:, None], v[None, :]) for v in (area, bottom, top))
    b_bottom, b_top = (np.where(i_small, v[None, :], v[:, None]) for v in (bottom, top))
    hangs = ((s_area <= config.handle_max_area) & (s_bottom >= config.float_height) & (s_bottom >= b_bottom)
             & (s_top <= b_top + tol))
    hists = [p.hist for p in pieces]
    if any(h is None for h in hists):
        alike = np.ones((n, n), dtype=bool)
    else:
        h = np.stack(hists)
        alike = np.minimum(h[:, None, :], h[None, :, :]).sum(axis=2) >= config.colour_similarity - 1e-9
    boxes = [(p.bpx_lo, p.bpx_hi) if len(p.bpx) else (np.zeros(2), np.zeros(2)) for p in pieces]
    lo = np.array([b[0] for b in boxes])
    hi = np.array([b[1] for b in boxes])
    gap = np.maximum(0.0, np.maximum(lo[:, None] - hi[None, :], lo[None, :] - hi[:, None]))
    near = np.hypot(gap[..., 0], gap[..., 1]) <= config.join_gap_px + 1e-6
    maybe = np.where(level, alike | near, hangs) & has_boundary[:, None] & has_boundary[None, :]
    ii, jj = np.nonzero(np.triu(maybe, k=1))  # row-major: i ascending, then j
    return list(zip(ii.tolist(), jj.tolist()))


def rejoin(pieces: list[_Piece], z: np.ndarray, fg: np.ndarray, owner: np.ndarray,
           config: SegmentConfig) -> np.ndarray:
    """(P,) int root piece of each piece after the re-joining rules (see the module docstring)."""
    n = len(pieces)
    parent = np.arange(n)

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in _candidate_pairs(pieces, config):
        a, b = pieces[i], pieces[j]
        alike = colour_similarity(a.hist, b.hist) >= config.colour_similarity
        if abs(a.top - b.top) > config.join_top_tolerance:
            small, big = (a, b) if len(a.pix) < len(b.pix) else (b, a)
            if _hangs_on(small, big, config):
                parent[find(i)] = find(j)
            continue
        if not alike and _box_gap(a, b) > config.join_gap_px:
            continue  # only the seam and occluder rules could join them, and both need alike colours
        ka, k, gap_px = _closest_boundary_pixels(a, b)
        same = False
        if gap_px <= config.join_gap_px:
            if alike:
                d3 = a.tree3.query(b.bxyz, k=1, distance_upper_bound=config.join_distance + 1e-9)[0].min()
                same = d3 <= config.join_distance
            if not same:
                near_p, far_p = (a, b) if a.z < b.z else (b, a)
                same = _inside_container(far_p, near_p, config)
        elif alike:
            # The gap along the closest pixels and along the line between the centroids.
            z_near = min(a.z, b.z)
            occluded = max(_occluded_gap(a.bpx[ka], b.bpx[k], z, fg, owner, (i, j), z_near, config),
                           _occluded_gap(a.centre_px, b.centre_px, z, fg, owner, (i, j), z_near, config))
            same = occluded >= config.occluded_fraction
        if same:
            parent[find(i)] = find(j)
    # Nested: a group whose footprint lies inside another's, not above its top, is inside it (the bottom
    # of a bowl or pot seen over the rim). A stacked object is inside the footprint too, but above the top.
    # Hull facets per group, kept until the group changes; a pair is tried only when the inner group's
    # centroid is inside the outer one's box (needed, bar a far-off tenth, for 90% inside its hull).
    # The footprint statistics of each group are kept until the group changes, too.
    hull_eq: dict[tuple[int, ...], np.ndarray | None] = {}
    stats: dict[tuple[int, ...], tuple] = {}
    changed = True
    while changed:
        changed = False
        root_of = [find(i) for i in range(n)]
        groups: dict[int, list[int]] = {}
        for i, r in enumerate(root_of):
            groups.setdefault(r, []).append(i)
        roots = sorted(groups)
        key_of = {r: tuple(groups[r]) for r in roots}
        for key in key_of.values():
            if key not in stats:
                uv_r = np.concatenate([pieces[i].uv for i in key])
                u_r, v_r = uv_r[:, 0], uv_r[:, 1]  # the box column by column (the same extremes, faster)
                stats[key] = (uv_r, max(pieces[i].top for i in key), tuple(uv_r.mean(axis=0).tolist()),
                              (float(u_r.min()), float(v_r.min())), (float(u_r.max()), float(v_r.max())))
        for r_in in roots:
            uv_in, top_in, (cu, cv), _, _ = stats[key_of[r_in]]
            for r_out in roots:
                key = key_of[r_out]
                uv_out, top_out, _, (lo_u, lo_v), (hi_u, hi_v) = stats[key]
                if r_in == r_out or top_in > top_out + config.join_top_tolerance:
                    continue
                if len(uv_out) < 3 or len(uv_in) > len(uv_out):
                    continue
                if cu < lo_u or cv < lo_v or cu > hi_u or cv > hi_v:
                    continue
                if key not in hull_eq:
                    hull_eq[key] = hull_equations(uv_out)
                if hull_eq[key] is None:
                    continue
                inside = points_in_hull_2d(uv_in, uv_out, hull_eq[key]).mean()
                if inside >= config.nested_fraction:
                    parent[r_in] = r_out
                    changed = True
                    break
            if changed:
                break
    return np.array([find(i) for i in range(n)])


def fill_from_nearest(labels: np.ndarray, where: np.ndarray, max_distance: float | np.ndarray,
                      z: np.ndarray | None = None, jump: float = 0.0) -> np.ndarray:
    """(H, W) int32 copy of ``labels`` where the 0 pixels of ``where`` (bool) take the label of the nearest
    labelled pixel if it is within ``max_distance`` pixels (a number or an (H, W) array; OpenCV's exact
    Euclidean distance transform
    with nearest-pixel labels) and, given the (H, W) depth ``z``, if the depth is continuous: within
    ``jump`` x z per pixel of distance, as between grid neighbours."""
    empty = labels == 0
    if not empty.any() or empty.all():
        return labels
    dist, nearest = cv2.distanceTransformWithLabels(empty.astype(np.uint8), cv2.DIST_L2,
                                                    cv2.DIST_MASK_PRECISE, labelType=cv2.DIST_LABEL_PIXEL)
    # ``nearest`` numbers the zero pixels of the input (the labelled ones) 1.. in raster order.
    source = np.concatenate([[-1], np.flatnonzero(~empty)])
    fill = np.flatnonzero(where & empty & (dist <= max_distance))
    src = source[nearest.ravel()[fill]]
    if z is not None:
        zf, zs = z.ravel()[fill], z.ravel()[src]
        with np.errstate(invalid="ignore"):
            ok = np.abs(zf - zs) <= jump * zs * np.maximum(dist.ravel()[fill], 1.0)
        fill, src = fill[ok], src[ok]
    out = labels.copy()
    out.ravel()[fill] = labels.ravel()[src]
    return out


def _members(flat: np.ndarray, wanted: np.ndarray, count: int,
             candidates: np.ndarray | None = None) -> list[np.ndarray]:
    """(K,) ascending indices of the pixels of each label in ``wanted``, for (N,) integer labels in
    [-1, count]: one pass per label for a few labels, else one stable sort of the wanted labels' pixels
    only (on 16-bit copies when they fit: NumPy sorts those by radix; the pixels of no piece, most of a
    crop, are left out by one table look-up, or by ``candidates``: (M,) ascending indices known to hold
    every pixel of the wanted labels)."""
    if candidates is None:
        if len(wanted) <= 6:
            return [np.flatnonzero(flat == lab) for lab in wanted]
        take = np.zeros(count + 2, dtype=bool)
        take[np.asarray(wanted, dtype=np.int64) + 1] = True
        candidates = np.flatnonzero(take[flat + 1])
    lab = flat[candidates]
    order = candidates[np.argsort(lab.astype(np.int16) if count < np.iinfo(np.int16).max else lab, kind="stable")]
    # Label k's pixels are order[start[k + 1]:start[k + 2]], start = [0, cumulative counts of -1, 0, ...].
    start = np.concatenate([[0], np.cumsum(np.bincount(lab + 1, minlength=count + 2))])
    return [order[start[k + 1]:start[k + 2]] for k in wanted]


def segment_regions(frame: Frame, config: SegmentConfig) -> Segmentation:
    """Segment one organised frame with kinrec's region growing ("auto")."""
    clock = StageClock()
    tables, groups, table_of = region_groups(frame, config, clock)
    if len(tables) > 1 and config.edge_wall_depth > 0:
        # The pieces were tested against the first table's edge; a wall at a further table's edge
        # is found here, per object and its own table.
        further = [k for k, t in enumerate(table_of) if t != 0]
        walls = {k for k, wall in zip(further, edge_walls(frame, [groups[k] for k in further], tables,
                                                          [table_of[k] for k in further], config.edge_wall_depth))
                 if wall}
        groups = [g for k, g in enumerate(groups) if k not in walls]
        table_of = [t for k, t in enumerate(table_of) if k not in walls]
    objects = make_objects(frame, groups, tables, table_of) if tables else []
    clock.lap("objects")
    return Segmentation(tables, objects, clock.done(), "auto")


def hull_edge_distance(uv: np.ndarray, equations: np.ndarray) -> np.ndarray:
    """(N,) distance (m) of (N, 2) plane coordinates from the edge of the convex hull of facets
    ``equations`` (``hull_equations``: unit normals, a u + b v + c <= 0 inside), on either side.

    The largest facet distance is minus the distance in from the nearest edge inside the hull and a
    lower bound of the distance out outside it (exact but in the corners' wedges)."""
    u, v = uv[:, 0], uv[:, 1]
    outside = np.full(len(u), -np.inf)
    for a, b, c in equations:
        np.maximum(outside, u * a + v * b + c, out=outside)
    return np.abs(outside)


def hugs_hull_edge(uv: np.ndarray, equations: np.ndarray | None, depth: float) -> bool:
    """Do (N, 2) plane coordinates, all but 5 %, lie within ``depth`` (m) of the edge of the convex hull
    of facets ``equations`` (``hull_edge_distance``), on either side (points over another support, far
    outside, do not hug it)?

    A wall that rises from the edge of a support (a shelf bin's sides, a tote's rim, a wall the table
    is pushed against) meets the prism only along that edge: its points project onto the support
    within a noise band of the hull's boundary. An object's visible faces reach further in.
    """
    return hugging_hull_edge([uv], equations, depth)[0]


def hugging_hull_edge(uvs: list[np.ndarray], equations: np.ndarray | None, depth: float) -> list[bool]:
    """``hugs_hull_edge`` of each (N_i, 2) array of ``uvs``, with one pass over the hull's facets."""
    if equations is None or not uvs:
        return [False] * len(uvs)
    ends = np.cumsum([len(uv) for uv in uvs]).tolist()
    dist = hull_edge_distance(np.concatenate(uvs), equations)
    return [bool(e > s and percentiles(dist[s:e], (95,))[0] < depth) for s, e in zip([0, *ends[:-1]], ends)]


def edge_walls(frame: Frame, groups: list[np.ndarray], tables: list[TablePlane], table_of: list[int],
               depth: float) -> list[bool]:
    """Which (K,) int64 flat pixel-index ``groups`` of ``frame`` are walls standing on the edge of
    their table (``table_of``: its index in ``tables``), not objects on it (``hugs_hull_edge``)."""
    walls = [False] * len(groups)
    for t in sorted(set(table_of)):
        ks = [k for k, tk in enumerate(table_of) if tk == t]
        plane = tables[t].coefficients
        # the 95th percentile of ~1000 points of a group is plenty
        uvs = [plane_coordinates(np.take(frame.points, groups[k][:: max(1, len(groups[k]) // 1000)], axis=0), plane)
               for k in ks]
        for k, wall in zip(ks, hugging_hull_edge(uvs, table_hull_equations(tables[t]), depth)):
            walls[k] = wall
    return walls


def table_hull_equations(table: TablePlane) -> np.ndarray | None:
    """(F, 3) ``hull_equations`` of a table's hull in its plane coordinates, None if degenerate."""
    return hull_equations(plane_coordinates(table.hull, table.coefficients)) if len(table.hull) >= 3 else None


def region_groups(frame: Frame, config: SegmentConfig,
                  clock: StageClock) -> tuple[list[TablePlane], list[np.ndarray], list[int]]:
    """The tables of an organised frame (none when there is no plane), its objects as (K,) int64 flat
    pixel-index groups, in no particular order (``make_objects`` ranks them), and the table index of each
    group; ``clock`` gets the stages."""
    if frame.shape is None:
        raise ValueError("the region-growing segmenter needs an organised frame")
    h, w = frame.shape
    work = in_work_space(frame.points, config)
    try:
        tables, heights = table_from_grid(frame, config, work)
    except ValueError:
        return [], [], []
    clock.lap("plane")
    height, table_px = heights_over_tables(frame, tables, heights, config, work)
    table = tables[0]  # the plane coordinates the re-joining rules compare footprints in
    fg_full = foreground_mask(frame, height, table, config, work)
    for extra in tables[1:]:
        fg_full |= foreground_mask(frame, height, extra, config, work)
    rows, cols = np.flatnonzero(fg_full.any(axis=1)), np.flatnonzero(fg_full.any(axis=0))
    clock.lap("prism")
    if len(rows) == 0:
        return tables, [], []
    m = int(config.crease_offset_px) + int(config.depth_smoothing_px)
    r0, r1 = max(rows[0] - m, 0), min(rows[-1] + m + 1, h)
    c0, c1 = max(cols[0] - m, 0), min(cols[-1] + m + 1, w)
    fg = fg_full[r0:r1, c0:c1]
    z_full = frame.points[:, 2].reshape(h, w)
    z = z_full[r0:r1, c0:c1]
    # Without intrinsics, assume a Kinect's field of view at this resolution.
    fx = frame.intrinsics.fx if frame.intrinsics is not None else KINECT_FX * w / 640
    inv = smoothed_inverse_depth(z, fg, int(config.depth_smoothing_px))
    crease = concave_creases(inv, fg, config.crease_offset_px, config.crease_angle, fx)
    clock.lap("creases")
    count, labels = grid_components(fg & ~crease, z, config.depth_jump)
    if frame.colors is not None and config.colour_split_distance > 0:
        colours = frame.colors.reshape(h, w, 3)[r0:r1, c0:c1]
        count, labels = split_by_colour(labels, count, colours, (z / fx) ** 2, config)
    clock.lap("grow")

    cw = c1 - c0
    to_frame = (np.arange(r0, r1)[:, None] * w + np.arange(c0, c1)).ravel()
    pixel_area = (z.ravel().astype(np.float64) / fx) ** 2  # m^2 a pixel covers, facing the camera
    lab1 = labels + 1  # label -1 -> 0
    areas = np.bincount(lab1.ravel(), weights=pixel_area, minlength=count + 1)  # bin 0 (no piece) unused
    # A pixel is on a boundary when its 3 x 3 neighbourhood holds another label: there its minimum and
    # maximum differ (OpenCV has no 32-bit integer morphology: 16 bits hold the labels almost always).
    lab1m = lab1.astype(np.uint16 if count + 1 <= np.iinfo(np.uint16).max else np.float32)  # exact
    boundary = cv2.erode(lab1m, np.ones((3, 3), np.uint8)) != cv2.dilate(lab1m, np.ones((3, 3), np.uint8))
    piece_labels = np.flatnonzero(areas[1:] >= config.piece_min_area)
    pieces = _pieces(_members(labels.ravel(), piece_labels, count), areas[piece_labels + 1], cw, to_frame, frame,
                     table, height, boundary)
    wall_px = None
    if config.edge_wall_depth > 0 and pieces:  # walls at the table's edge join no object (hugs_hull_edge)
        wall = np.array(hugging_hull_edge([p.uv for p in pieces], table_hull_equations(table),
                                          config.edge_wall_depth))
        if wall.any():
            wall_px = np.zeros(fg.size, dtype=bool)
            wall_px[np.concatenate([p.pix for p, w_ in zip(pieces, wall) if w_])] = True
            wall_px = wall_px.reshape(fg.shape)
            pieces = [p for p, w_ in zip(pieces, wall) if not w_]
            piece_labels = piece_labels[~wall]
    # Piece index per label (-1 for debris and unlabelled pixels), then per pixel.
    piece_of = np.full(count + 1, -1, dtype=np.int32)
    piece_of[np.asarray(piece_labels, dtype=np.int64) + 1] = np.arange(len(pieces))
    owner = piece_of[lab1]
    roots = rejoin(pieces, z, fg, owner, config) if len(pieces) > 1 else np.zeros(len(pieces), dtype=np.int64)
    clock.lap("rejoin")

    root_of = np.zeros(count + 1, dtype=np.int32)  # 0 none, root piece + 1
    root_of[np.asarray(piece_labels, dtype=np.int64) + 1] = np.asarray(roots, dtype=np.int32) + 1
    joined = root_of[lab1]
    # Crease pixels and debris: nearest object within the probe length, if still foreground.
    # The object's lowest centimetre (below height_min, above the table's noise) next to it, too.
    hc = height.reshape(h, w)[r0:r1, c0:c1]
    with np.errstate(invalid="ignore"):
        base = (hc >= config.base_height) & (hc < config.height_min) & ~fg
    reach = np.where(fg, np.float32(config.crease_offset_px), np.float32(config.base_reach_px))
    joined = fill_from_nearest(joined, (fg if wall_px is None else fg & ~wall_px) | base, reach, z,
                               config.depth_jump)
    jf = joined.ravel()
    n_lab = int(jf.max()) + 1
    # Each object's area over its pixels but the base band: bincount adds a label's weights in pixel
    # order, so over the labelled pixels alone the sums are those over the whole crop.
    labelled = np.flatnonzero(jf)
    weights = pixel_area[labelled]
    weights[base.ravel()[labelled]] = 0.0
    obj_area = np.bincount(jf[labelled], weights=weights, minlength=n_lab)
    keep = [lab for lab in range(1, n_lab) if obj_area[lab] >= config.object_min_area]
    groups = [to_frame[pix] for pix in _members(jf, np.array(keep, dtype=np.int64), n_lab, labelled)]
    # Each object stands on the table under most of its pixels.
    table_of = [0 if table_px is None else int(np.bincount(table_px[g]).argmax()) for g in groups]
    clock.lap("fill")
    return tables, groups, table_of

