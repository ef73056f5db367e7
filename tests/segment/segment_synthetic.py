"""Synthetic organised frames for exact tests: a table plane and axis-aligned boxes, ray-cast from a
pinhole camera looking down at the table (no noise, so every expected count is exact)."""

from __future__ import annotations

import numpy as np

from kinrec.frame import Frame, Intrinsics

# World frame: table z = 0, +z up. The camera is 0.7 m above, 0.7 m in front (-y), looking at the origin.
CAM_POS = np.array([0.0, -0.7, 0.7])


def _camera_axes() -> np.ndarray:
    """(3, 3) rows = camera x (right), y (down), z (forward) expressed in the world frame."""
    fwd = -CAM_POS / np.linalg.norm(CAM_POS)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    return np.stack([right, down, fwd])


Table = tuple[tuple[float, float], tuple[float, float], float]  # (x0, y0), (x1, y1) of a top at height z


def render(boxes: list[tuple[tuple[float, float, float], tuple[float, float, float]]],
           table_half: float = 0.5, width: int = 320, height: int = 240,
           colors: list[tuple[int, int, int]] | None = None,
           tables: list[Table] | None = None) -> tuple[Frame, np.ndarray]:
    """Ray-cast boxes (each (min xyz, max xyz), world metres) on a square table of half-size
    ``table_half`` (or on the rectangular table tops ``tables``). Returns the organised frame (camera
    frame, NaN where nothing is hit) and the (H*W,) int label of the first hit: 0 none, 1 table,
    2 + k box k."""
    intr = Intrinsics().scaled(width, height)
    axes = _camera_axes()
    u, v = np.meshgrid(np.arange(width), np.arange(height))
    rays_cam = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u, dtype=float)],
                        axis=-1).reshape(-1, 3)
    rays = rays_cam @ axes  # world directions
    best = np.full(len(rays), np.inf)
    label = np.zeros(len(rays), dtype=np.int64)
    if tables is None:
        tables = [((-table_half, -table_half), (table_half, table_half), 0.0)]
    with np.errstate(divide="ignore", invalid="ignore"):
        for (x0, y0), (x1, y1), top in tables:
            t_table = (top - CAM_POS[2]) / rays[:, 2]
            hit = CAM_POS + t_table[:, None] * rays
            on = ((t_table > 0) & (t_table < best) & (hit[:, 0] >= x0) & (hit[:, 0] <= x1) & (hit[:, 1] >= y0)
                  & (hit[:, 1] <= y1))
            best[on] = t_table[on]
            label[on] = 1
        for k, (lo, hi) in enumerate(boxes):
            lo, hi = np.asarray(lo, float), np.asarray(hi, float)
            t1 = (lo - CAM_POS) / rays
            t2 = (hi - CAM_POS) / rays
            t_near = np.nanmax(np.minimum(t1, t2), axis=1)
            t_far = np.nanmin(np.maximum(t1, t2), axis=1)
            box_hit = (t_near <= t_far) & (t_near > 0) & (t_near < best)
            best[box_hit] = t_near[box_hit]
            label[box_hit] = 2 + k
    best[label == 0] = 1.0  # placeholder distance, NaN below
    pts_world = CAM_POS + best[:, None] * rays
    pts_cam = (pts_world - CAM_POS) @ axes.T
    pts_cam[label == 0] = np.nan
    rgb = np.zeros((len(rays), 3), dtype=np.uint8)
    palette = colors or [(200, 40, 40), (40, 200, 40), (40, 40, 200), (200, 200, 40), (40, 200, 200)]
    rgb[label == 1] = (150, 120, 90)
    for k in range(len(boxes)):
        rgb[label == 2 + k] = palette[k % len(palette)]
    frame = Frame(points=pts_cam.astype(np.float32), colors=rgb, shape=(height, width), intrinsics=intr)
    return frame, label


def table_plane_camera() -> np.ndarray:
    """(4,) the table plane z_world = 0 in camera coordinates, oriented towards the camera (d > 0)."""
    axes = _camera_axes()
    n_cam = axes @ np.array([0.0, 0.0, 1.0])
    # A world point p_w maps to p_c = axes (p_w - C); the table point below the camera: p_w = (0, -0.7, 0).
    p_c = axes @ (np.array([0.0, -0.7, 0.0]) - CAM_POS)
    d = -n_cam @ p_c
    return np.append(n_cam, d) if d > 0 else -np.append(n_cam, d)


def kinect_noise(frame: Frame, seed: int = 0) -> Frame:
    """The frame as a Kinect v1 would see it: disparity (inverse depth) with noise of half a 1/8-pixel
    step and quantised to that step (2.85e-3 m^-1, i.e. 2.9 mm at 1 m), each point moved along its ray."""
    rng = np.random.default_rng(seed)
    p = frame.points.astype(np.float64)
    z = p[:, 2]
    step = 2.85e-3
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.round((1 / z + rng.normal(0, 0.5 * step, len(z))) / step) * step
        q = p * ((1 / w) / z)[:, None]
    return Frame(points=q.astype(np.float32), colors=frame.colors, shape=frame.shape,
                 intrinsics=frame.intrinsics)


def table_lift(y: np.ndarray | float, rise: float, bend: float = -0.5) -> np.ndarray:
    """Height (m) of a table top bent up from world y = ``bend`` to the far edge (y = +0.5 m), where it is
    ``rise`` higher, quadratically (flat before the bend)."""
    return rise * np.clip((np.asarray(y, dtype=float) - bend) / (0.5 - bend), 0, 1) ** 2


def warp_table(frame: Frame, label: np.ndarray, rise: float, bend: float = -0.5) -> Frame:
    """The frame with its table top bent up towards the far edge by ``rise`` metres there (``table_lift``:
    a warped top, or a sensor's depth distortion growing with distance): each table pixel's ray now
    meets the bent surface."""
    axes = _camera_axes()
    p = frame.points.astype(np.float64).copy()
    table = label == 1
    world = p[table] @ axes + CAM_POS
    lift = table_lift(world[:, 1], rise, bend)
    rays = world - CAM_POS
    t = (lift - CAM_POS[2]) / rays[:, 2]  # along each ray to the lifted height
    p[table] = (t[:, None] * rays) @ axes.T
    return Frame(points=p.astype(np.float32), colors=frame.colors, shape=frame.shape,
                 intrinsics=frame.intrinsics)


def render_level_camera(box: tuple[tuple[float, float, float], tuple[float, float, float]],
                        table_y: float = 0.3, wall_z: float = 1.2, width: int = 640,
                        height: int = 480) -> tuple[Frame, np.ndarray]:
    """A camera held level (axes as the camera's: x right, y down, z forward) before a wall (z = wall_z,
    most of the image) and a table top (y = table_y below the camera, the bottom rows) with one box (min,
    max corners in camera coordinates) on it. Returns the frame and the (N,) label: 1 table, 2 box, 3 wall."""
    intr = Intrinsics().scaled(width, height)
    u, v = np.meshgrid(np.arange(width), np.arange(height))
    rays = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u, dtype=float)],
                    axis=-1).reshape(-1, 3)
    best = np.full(len(rays), wall_z)  # ray parameter t = z, since the rays have z = 1
    label = np.full(len(rays), 3, dtype=np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_table = table_y / rays[:, 1]
        on = (t_table > 0) & (t_table < best)
        best[on], label[on] = t_table[on], 1
        lo, hi = np.asarray(box[0], float), np.asarray(box[1], float)
        t1, t2 = lo / rays, hi / rays
        t_near = np.nanmax(np.minimum(t1, t2), axis=1)
        t_far = np.nanmin(np.maximum(t1, t2), axis=1)
        hit = (t_near <= t_far) & (t_near > 0) & (t_near < best)
        best[hit], label[hit] = t_near[hit], 2
    rgb = np.array([[0, 0, 0], [150, 120, 90], [200, 40, 40], [220, 220, 210]], dtype=np.uint8)[label]
    frame = Frame(points=(best[:, None] * rays).astype(np.float32), colors=rgb, shape=(height, width),
                  intrinsics=intr)
    return frame, label
