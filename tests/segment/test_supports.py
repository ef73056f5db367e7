"""Supports other than a table top seen from the front: a shelf bin's floor through its opening and a
tote's floor seen from straight above (Amazon-Picking-Challenge-style frames), ray-cast exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest
from segment_synthetic import kinect_noise

from kinrec.frame import Frame, Intrinsics
from kinrec.segment import SegmentConfig, segment
from kinrec.segment.region import hugs_hull_edge, support_plane

Box = tuple[tuple[float, float, float], tuple[float, float, float]]
WALL, RED, BLUE = (200, 200, 195), (200, 40, 40), (40, 40, 200)


def cast(boxes: list[Box], colors: list[tuple[int, int, int]], pitch_deg: float,
         camera: tuple[float, float, float], width: int = 640, height: int = 480) -> tuple[Frame, np.ndarray]:
    """Ray-cast axis-aligned boxes given in a level frame (x right, y down, z ahead) from a pinhole
    camera at ``camera`` tilted down by ``pitch_deg``. Returns the organised frame (camera coordinates,
    NaN where nothing is hit) and the (H*W,) label of the first hit (0 none, k + 1 box k)."""
    intr = Intrinsics().scaled(width, height)
    u, v = np.meshgrid(np.arange(width), np.arange(height))
    rays_cam = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u, dtype=float)],
                        axis=-1).reshape(-1, 3)
    a = math.radians(pitch_deg)
    to_level = np.array([[1, 0, 0], [0, math.cos(a), math.sin(a)], [0, -math.sin(a), math.cos(a)]])
    rays = rays_cam @ to_level.T
    origin = np.asarray(camera, dtype=float)
    best = np.full(len(rays), np.inf)
    label = np.zeros(len(rays), dtype=np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        for k, (lo, hi) in enumerate(boxes):
            t1 = (np.asarray(lo) - origin) / rays
            t2 = (np.asarray(hi) - origin) / rays
            near = np.nanmax(np.minimum(t1, t2), axis=1)
            far = np.nanmin(np.maximum(t1, t2), axis=1)
            hit = (near <= far) & (near > 0) & (near < best)
            best[hit], label[hit] = near[hit], k + 1
    points = np.where(np.isfinite(best), best, 1.0)[:, None] * rays_cam  # the camera frame: same t
    points[label == 0] = np.nan
    rgb = np.asarray([(0, 0, 0), *colors], dtype=np.uint8)[label]
    return Frame(points=points.astype(np.float32), colors=rgb, shape=(height, width), intrinsics=intr), label


def shelf_bin(pitch_deg: float) -> tuple[Frame, np.ndarray]:
    """A shelf's front face 0.5 m ahead (most of the frame) with a 28 x 22 cm opening into a 43 cm deep
    bin, the camera 16 cm above the bin's floor; on the floor a 8 x 10 x 6 cm box (label 10) and a
    4 cm tall one (label 11). Labels: 1 floor, 2 ceiling, 3-4 sides, 5 back, 6-9 front face."""
    x0, x1, top, floor, z0, z1 = -0.14, 0.14, -0.06, 0.16, 0.50, 0.93
    boxes = [((x0, floor, z0), (x1, floor + 0.02, z1)), ((x0, top - 0.02, z0), (x1, top, z1)),
             ((x0 - 0.02, top, z0), (x0, floor, z1)), ((x1, top, z0), (x1 + 0.02, floor, z1)),
             ((x0, top, z1), (x1, floor, z1 + 0.02)),
             ((-0.6, -0.5, z0 - 0.02), (0.6, top, z0)), ((-0.6, floor, z0 - 0.02), (0.6, 0.6, z0)),
             ((-0.6, top, z0 - 0.02), (x0, floor, z0)), ((x1, top, z0 - 0.02), (0.6, floor, z0)),
             ((-0.06, 0.06, 0.62), (0.02, floor, 0.68)), ((0.05, 0.12, 0.70), (0.11, floor, 0.78))]
    return cast(boxes, [WALL] * 9 + [RED, BLUE], pitch_deg, (0.0, -0.02, 0.0))


def tote(wall_height: float) -> tuple[Frame, np.ndarray]:
    """A 60 x 40 cm tote 0.8 m under a camera looking straight down (level frame: z down), its four
    walls ``wall_height`` tall; a 10 x 10 x 8 cm box (label 6) and a 3 cm tall one (label 7) on its
    floor. Labels: 1 floor, 2-5 walls."""
    f, h = 0.82, wall_height
    boxes = [((-0.3, -0.2, f - 0.02), (0.3, 0.2, f)),
             ((-0.32, -0.22, f - 0.02 - h), (-0.3, 0.22, f)), ((0.3, -0.22, f - 0.02 - h), (0.32, 0.22, f)),
             ((-0.32, -0.22, f - 0.02 - h), (0.32, -0.2, f)), ((-0.32, 0.2, f - 0.02 - h), (0.32, 0.22, f)),
             ((-0.1, -0.05, 0.72), (0.0, 0.05, f - 0.02)), ((0.08, 0.0, 0.77), (0.16, 0.1, f - 0.02))]
    return cast(boxes, [(120, 120, 120)] + [(60, 90, 160)] * 4 + [RED, (40, 200, 40)], 0.0, (0.0, 0.0, 0.0))


def _objects_as_labels(seg, label: np.ndarray) -> list[int]:
    """The ground-truth label holding most of each found object's points (largest object first)."""
    return [int(np.bincount(label[o.indices]).argmax()) for o in seg.objects]


def _iou(seg, label: np.ndarray, want: int) -> float:
    truth = set(np.flatnonzero(label == want).tolist())
    return max(len(truth & set(o.indices.tolist())) / len(truth | set(o.indices.tolist())) for o in seg.objects)


@pytest.mark.parametrize("pitch", [20.0, 30.0])
@pytest.mark.parametrize("noisy", [False, True])
def test_a_shelf_bins_floor_is_the_support_not_the_shelfs_front(pitch, noisy):
    """The front face fills ~75 % of the frame and faces the camera; the bin's floor (~5 %) is the
    support, and the bin's walls standing on its edges are not objects."""
    frame, label = shelf_bin(pitch)
    frame = kinect_noise(frame, seed=3) if noisy else frame
    assert np.mean(np.isin(label, (6, 7, 8, 9))) > 0.6 and np.mean(label == 1) < 0.1
    seg = segment(frame, "auto")
    up = np.array([0.0, -math.cos(math.radians(pitch)), -math.sin(math.radians(pitch))])  # the level up
    assert seg.tables[0].normal @ up > 0.99
    assert sorted(_objects_as_labels(seg, label)) == [10, 11]
    assert _iou(seg, label, 10) > 0.8 and _iou(seg, label, 11) > 0.8


@pytest.mark.parametrize("wall_height", [0.1, 0.25])
def test_a_totes_floor_is_the_support_and_its_walls_are_no_objects(wall_height):
    """Straight down into a tote: its floor faces the camera (no plane tilts up in the image but the
    wall nearest the image's bottom, which is not the support); the walls on the floor's edges are not
    objects."""
    frame, label = tote(wall_height)
    seg = segment(frame, "auto")
    assert abs(seg.tables[0].normal[2]) > 0.99
    assert sorted(_objects_as_labels(seg, label)) == [6, 7]
    assert _iou(seg, label, 6) > 0.8 and _iou(seg, label, 7) > 0.8


def test_without_the_edge_wall_rule_a_bins_wall_is_an_object():
    """The rule is what keeps the walls out (``edge_wall_depth`` 0 turns it off)."""
    frame, label = shelf_bin(20.0)
    labels = _objects_as_labels(segment(frame, "auto", SegmentConfig(edge_wall_depth=0.0)), label)
    assert any(lab in (2, 3, 4, 5) for lab in labels)


def test_a_wall_is_taken_over_by_the_floor_it_stands_on():
    """Sampled points: a wall (the larger plane) whose normal tilts up in the image by 20 degrees (a
    camera rolled or pitched up) and a floor at a right angle to it tilting up 70 degrees: the floor is
    the support; a floor parallel under a table does not take over from the table."""
    rng = np.random.default_rng(1)
    a = math.radians(20.0)
    wall_n = np.array([0.0, -math.sin(a), -math.cos(a)])
    floor_n = np.array([0.0, -math.cos(a), math.sin(a)])

    def plane_points(normal, offset, n):
        basis = np.linalg.svd(normal[None])[2][1:]
        return rng.uniform(-0.4, 0.4, (n, 2)) @ basis + normal * -offset

    wall = plane_points(wall_n, 1.0, 3000) + [0, 0, 0]
    floor = plane_points(floor_n, 0.4, 1500)
    plane, inliers = support_plane(np.concatenate([wall, floor]), SegmentConfig())
    assert abs(plane[:3] @ floor_n) > 0.999 and inliers[3000:].mean() > 0.95
    table = plane_points(floor_n, 0.4, 3000)
    under = plane_points(floor_n, 1.1, 2000)
    plane, _ = support_plane(np.concatenate([table, under]), SegmentConfig())
    assert plane[3] == pytest.approx(0.4, abs=0.01)


def test_hugs_hull_edge():
    """Points along a unit square's left edge hug it, on either side; points spread over it or far
    outside do not."""
    from kinrec.segment.geometry import hull_equations

    eq = hull_equations(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]))
    rng = np.random.default_rng(0)
    strip = np.stack([rng.uniform(0, 0.01, 200), rng.uniform(0, 1, 200)], axis=1)
    assert hugs_hull_edge(strip, eq, 0.025)
    assert not hugs_hull_edge(strip + [0.05, 0.0], eq, 0.025)
    assert not hugs_hull_edge(rng.uniform(0, 1, (200, 2)), eq, 0.025)
    assert hugs_hull_edge(strip - [0.011, 0.0], eq, 0.025)  # astride the edge
    assert not hugs_hull_edge(strip - [0.5, 0.0], eq, 0.025)  # far outside: over another support
    assert not hugs_hull_edge(strip, None, 0.025)


def test_edge_walls_measures_each_group_against_its_own_table():
    """Two tables side by side (a plane 1 m from the camera, facing it): a strip standing on the second
    table's edge is a wall of it, an object in its middle is not; the same strip is far from the
    first table's edge, so measured against the first it is no wall."""
    from kinrec.segment.region import edge_walls
    from kinrec.segment.types import TablePlane

    plane = np.array([0.0, 0.0, -1.0, 1.0])  # z = 1, the normal towards the camera

    def square(x0, x1):
        return np.array([[x0, -0.3, 1.0], [x1, -0.3, 1.0], [x1, 0.3, 1.0], [x0, 0.3, 1.0]], dtype=np.float32)

    tables = [TablePlane(plane, square(-0.8, -0.2), 100), TablePlane(plane, square(0.2, 0.8), 100)]
    rng = np.random.default_rng(2)
    strip = np.stack([rng.uniform(0.2, 0.21, 300), rng.uniform(-0.3, 0.3, 300), rng.uniform(0.8, 0.99, 300)], 1)
    box = np.stack([rng.uniform(0.4, 0.5, 300), rng.uniform(-0.05, 0.05, 300), rng.uniform(0.9, 0.99, 300)], 1)
    frame = Frame(points=np.concatenate([strip, box]).astype(np.float32))
    groups = [np.arange(300), np.arange(300, 600)]
    assert edge_walls(frame, groups, tables, [1, 1], 0.025) == [True, False]
    assert edge_walls(frame, groups, tables, [0, 0], 0.025) == [False, False]
