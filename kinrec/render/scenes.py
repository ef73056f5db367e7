"""Synthetic table scenes with exact ground truth (``kinrec render scene``).

Objects stand upright on a textured table plane (world z = 0, +z up) at random poses: yaw uniform,
positions in a ``table_region`` around the origin. Clutter:

- ``low``: footprints (the circle about each object's z axis) at least ``gap`` apart, no contact;
- ``high``: each new object is put against one already placed (circles touching, up to ``gap_high``
  apart), so objects touch and hide each other from most cameras; when a flat object (``book``,
  height < ``flat_height``) is on the table, one other object is stacked on it (``support:
  stacked``), the flat one under it.

Cameras look at the objects' centre from ``distance`` 0.5-1.5 m, ``elevation`` 20-50 degrees above
the table (looking down), any azimuth; the distance is drawn where every object point is 0.5-1.5 m
deep as well (``far_limit``), and a camera is redrawn until every object is inside the image
(``keep_in_view``). Each scene is written as::

    out/scene_000.pcd          organised cloud, x y z rgb label (table 1, object i: 20 + 10 i, as mOSD)
    out/rgbd/scene_000_rgb.png, _depth.png (16-bit mm), _mask.png (16-bit: the same labels), camera.json
    out/groundtruth.json       kinrec's ground-truth format (docs/groundtruth.md) + BOP-style poses

so ``kinrec evaluate out/`` and ``kinrec train out/`` read it as they read mOSD, and the segmentation
bench scores it with ``score_scene(pred, frame.labels, gt_mask_labels)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from kinrec.errors import InputError
from kinrec.frame import Intrinsics
from kinrec.geometry import rigid_inverse, transform_points
from kinrec.render.mesh import MeshModel
from kinrec.render.models import table_plane
from kinrec.render.noise import KinectNoise, apply_kinect_noise
from kinrec.render.output import bop_pose, organised_frame, write_camera, write_json, write_rgbd_view
from kinrec.render.raycast import MeshScene, PlacedMesh, look_at

TABLE_LABEL = 1
CLUTTER_LEVELS = ("low", "high")


def object_label(i: int) -> int:
    """The ``label`` value of the i-th object of a scene (mOSD: 20-29 the first object, 30-39 ...)."""
    return 20 + 10 * i


@dataclass(frozen=True)
class SceneConfig:
    """How scenes are laid out and photographed (defaults: a Kinect on a robot looking at a table)."""

    clutter: str = "low"
    """``low`` (apart) or ``high`` (touching, stacked, occluding)."""
    table_region: tuple[float, float] = (0.7, 0.5)
    """Width and depth (m) of the area object centres are drawn from: a table-top workspace."""
    gap: float = 0.03
    """Minimum gap (m) between footprints at low clutter: segmentation sees separate objects."""
    gap_high: float = 0.006
    """At high clutter objects are placed 0 to this far (m) from a neighbour's footprint."""
    stack_probability: float = 0.7
    """At high clutter, the chance a scene with a flat object gets another object stacked on it."""
    flat_height: float = 0.05
    """Objects lower than this (m) are flat (books): others may stand on them."""
    distance: tuple[float, float] = (0.5, 1.5)
    """Range (m) of the camera's distance to the objects' centre: the Kinect v1's useful range for
    table-top objects (its 0.5 m near limit; the 1.5 m depth pass-through of PCL's table-top
    segmentation tutorial, ``kinrec.segment``'s ``z_max``: past it the ~6.5 mm depth step blurs
    them). With ``keep_in_view`` the distance is drawn only where every object point also lies
    inside it (``far_limit``)."""
    elevation_deg: tuple[float, float] = (20.0, 50.0)
    """Camera elevation above the table plane (degrees): looking down as a robot's head camera does."""
    table_size: tuple[float, float] = (1.6, 1.2)
    """The table top (m); beyond it the ray hits nothing (no depth), as a room too far for the Kinect."""
    keep_in_view: bool = True
    """Redraw the camera (up to ``camera_tries`` times) until every object lies inside the image and
    between ``near_limit`` and ``far_limit`` in depth, as a person framing a test scene would; else
    keep the best draw."""
    camera_tries: int = 50
    """Camera draws per scene when ``keep_in_view``."""
    near_limit: float = 0.5
    """Nearest depth (m) an object point may have for the camera to be kept (the Kinect v1 limit)."""
    far_limit: float | None = None
    """Farthest depth (m) an object point may have; None: ``distance``'s maximum, so "cameras
    0.5-1.5 m away" holds for every object, not only for the objects' centre (the objects spread
    over ``table_region`` lie up to ~0.4 m beyond it). ``inf`` puts no bound."""


@dataclass
class SceneObjectTruth:
    """One object of a rendered scene: what it is, where it is, how much of it the camera sees."""

    name: str
    category: str
    label: int
    pose: np.ndarray  # (4, 4) model -> camera
    world_pose: np.ndarray  # (4, 4) model -> world (table frame)
    support: str
    visible_fraction: float
    n_pixels: int
    bbox: tuple[int, int, int, int] | None

    @property
    def visibility(self) -> str:
        """mOSD-style class: ``full`` (>= 90 % of its unoccluded pixels visible), ``partial`` (>= 50 %), ``heavy``."""
        f = self.visible_fraction
        return "full" if f >= 0.9 else ("partial" if f >= 0.5 else "heavy")


@dataclass
class RenderedScene:
    """One scene: its images, the camera and the objects' ground truth."""

    stem: str
    rgb: np.ndarray
    depth: np.ndarray
    labels: np.ndarray  # (H, W) int32: 0 nothing / no depth, 1 table, 20 + 10 i object i
    cam_pose: np.ndarray  # (4, 4) camera -> world
    intrinsics: Intrinsics
    objects: list[SceneObjectTruth] = field(default_factory=list)


def _yaw_pose(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    t = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    t[:2, :2] = [[c, -s], [s, c]]
    t[:3, 3] = (x, y, z)
    return t


def place_objects(meshes: list[MeshModel], rng: np.random.Generator, config: SceneConfig
                  ) -> list[tuple[np.ndarray, str]]:
    """World poses (model -> world) and support (``table`` / ``stacked``) of each mesh, in order.

    Raises ``InputError`` when the objects do not fit on the table region (after 2000 tries each).
    """
    half = np.array(config.table_region) / 2
    placed: list[tuple[np.ndarray, float]] = []  # (x, y centre, radius) of table-standing objects
    out: list[tuple[np.ndarray, str] | None] = [None] * len(meshes)
    order = sorted(range(len(meshes)), key=lambda i: -meshes[i].footprint_radius)  # big ones first: they fit
    stack_on = stacked = None
    if config.clutter == "high":
        flats = [i for i in order if meshes[i].height < config.flat_height]
        others = [i for i in order if meshes[i].height >= config.flat_height]
        if flats and others and rng.random() < config.stack_probability:
            stack_on, stacked = flats[0], int(rng.choice(others))
            order = [stack_on] + [i for i in order if i not in (stack_on, stacked)] + [stacked]
    for i in order:
        m = meshes[i]
        yaw = float(rng.uniform(0, 2 * np.pi))
        if i == stacked and stack_on is not None and out[stack_on] is not None:
            base = out[stack_on][0]
            # within the flat object's top, away from its edge by the stacked object's radius when possible
            off = rng.uniform(-1, 1, 2) * max(0.0, meshes[stack_on].footprint_radius * 0.3)
            top = base @ np.array([off[0], off[1], meshes[stack_on].height, 1.0])
            out[i] = (_yaw_pose(top[0], top[1], top[2] + 1e-4, yaw), "stacked")
            continue
        r = m.footprint_radius
        for _ in range(2000):
            if config.clutter == "high" and placed:
                (cx, cy), cr = placed[int(rng.integers(len(placed)))]
                a = rng.uniform(0, 2 * np.pi)
                d = cr + r + rng.uniform(0, config.gap_high)
                xy = np.array([cx + d * np.cos(a), cy + d * np.sin(a)])
                min_gap = -1e-4
            else:
                xy = rng.uniform(-half, half)
                min_gap = config.gap
            if np.any(np.abs(xy) > half + 0.1):
                continue
            if all(np.linalg.norm(xy - p) >= r + pr + min_gap for p, pr in placed):
                break
        else:
            raise InputError(f"cannot place {len(meshes)} objects on a {config.table_region[0]} x "
                             f"{config.table_region[1]} m table region without overlap; use fewer objects")
        placed.append((xy, r))
        out[i] = (_yaw_pose(xy[0], xy[1], 0.0, yaw), "table")
    return [o for o in out if o is not None]


def _eye_direction(rng: np.random.Generator, config: SceneConfig) -> np.ndarray:
    """(3,) unit vector from the target to the camera: ``config.elevation_deg`` up, any azimuth."""
    elev = np.deg2rad(rng.uniform(*config.elevation_deg))
    az = rng.uniform(0, 2 * np.pi)
    return np.array([np.cos(elev) * np.cos(az), np.cos(elev) * np.sin(az), np.sin(elev)])


def random_camera(target: np.ndarray, rng: np.random.Generator, config: SceneConfig) -> np.ndarray:
    """(4, 4) camera -> world pose: ``config.distance`` from ``target``, ``config.elevation_deg`` up."""
    dist = rng.uniform(*config.distance)
    return look_at(target + dist * _eye_direction(rng, config), target)


def feasible_distances(points: np.ndarray, target: np.ndarray, eye_dir: np.ndarray, depth_range: tuple[float, float],
                       distance: tuple[float, float]) -> tuple[float, float]:
    """(lo, hi) camera distances to ``target`` along ``eye_dir`` at which every point's depth lies in
    ``depth_range``, within ``distance``; lo > hi when there is none.

    A camera at ``target + d eye_dir`` looking at ``target`` has optical axis ``-eye_dir``, so a
    point p has depth ``d - (p - target) . eye_dir``: linear in d, hence an interval.

    points: (N, 3) world coordinates; target, eye_dir: (3,), eye_dir unit length.
    """
    offset = (np.asarray(points, dtype=np.float64) - target) @ -np.asarray(eye_dir, dtype=np.float64)
    lo = max(distance[0], depth_range[0] - float(offset.min()))
    hi = min(distance[1], depth_range[1] - float(offset.max()))
    return lo, hi


def frame_camera(objects: list[tuple[MeshModel, np.ndarray]], target: np.ndarray, rng: np.random.Generator,
                 config: SceneConfig, intrinsics: Intrinsics) -> np.ndarray:
    """A camera that sees every object whole (``config.keep_in_view``).

    Each draw takes a direction (``config.elevation_deg``, any azimuth), then a distance to
    ``target`` uniform over those in ``config.distance`` that keep every object vertex between
    ``near_limit`` and ``far_limit`` in depth (``feasible_distances``; the whole range when none
    does). The first draw whose view also holds every vertex inside the image is kept; after
    ``camera_tries`` draws the one holding the largest share of vertices.
    """
    if not config.keep_in_view:
        return random_camera(target, rng, config)
    far = config.distance[1] if config.far_limit is None else config.far_limit
    depth_range = (config.near_limit, far)
    pts = np.concatenate([m.vertices[:: max(1, len(m.vertices) // 400)] @ p[:3, :3].T + p[:3, 3]
                          for m, p in objects])
    best, best_share = None, -1.0
    for _ in range(config.camera_tries):
        eye_dir = _eye_direction(rng, config)
        lo, hi = feasible_distances(pts, target, eye_dir, depth_range, config.distance)
        dist = rng.uniform(lo, hi) if lo <= hi else rng.uniform(*config.distance)
        cam = look_at(target + dist * eye_dir, target)
        local = transform_points(rigid_inverse(cam), pts).astype(np.float64)
        z = local[:, 2]
        ok = (z >= depth_range[0]) & (z <= depth_range[1])
        uv = intrinsics.project(np.where(ok[:, None], local, [0.0, 0.0, 1.0]))
        ok &= (uv[:, 0] >= 0) & (uv[:, 0] <= intrinsics.width - 1)
        ok &= (uv[:, 1] >= 0) & (uv[:, 1] <= intrinsics.height - 1)
        share = float(ok.mean())
        if share > best_share:
            best, best_share = cam, share
        if share == 1.0:
            break
    return best


def _bbox(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if not len(rows):
        return None
    return int(cols[0]), int(rows[0]), int(cols[-1]), int(rows[-1])


def render_scene(meshes: list[MeshModel], stem: str, rng: np.random.Generator, *,
                 config: SceneConfig | None = None, intrinsics: Intrinsics | None = None,
                 noise: str = "kinect", noise_model: KinectNoise | None = None) -> RenderedScene:
    """Lay out, photograph and annotate one scene (in memory; ``write_scene`` stores it)."""
    cfg = config or SceneConfig()
    intr = intrinsics or Intrinsics()
    poses = place_objects(meshes, rng, cfg)
    table = PlacedMesh(table_plane(cfg.table_size), np.eye(4))
    placed = [PlacedMesh(m, p) for m, (p, _) in zip(meshes, poses)] + [table]
    centre = np.mean([p[:3, 3] for p, _ in poses], axis=0)
    centre[2] = float(np.mean([p[2, 3] + m.height / 2 for m, (p, _) in zip(meshes, poses)]))
    cam = frame_camera([(m, p) for m, (p, _) in zip(meshes, poses)], centre, rng, cfg, intr)
    r = MeshScene(placed).render(cam, intr)
    depth, rgb = r.depth, r.rgb
    if noise == "kinect":
        depth, rgb = apply_kinect_noise(depth, rgb, r.cos_incidence, rng, noise_model)
    n = len(meshes)
    labels = np.zeros(r.instance.shape, dtype=np.int32)
    labels[r.instance == n + 1] = TABLE_LABEL
    for i in range(n):
        labels[r.instance == i + 1] = object_label(i)
    labels[depth <= 0] = 0  # no reading, no label (as mOSD's NaN points)
    world_to_cam = rigid_inverse(cam)
    objects = []
    for i, (m, (pose, support)) in enumerate(zip(meshes, poses)):
        alone = MeshScene([PlacedMesh(m, pose)]).render(cam, intr).instance > 0
        seen = r.instance == i + 1
        mask = labels == object_label(i)
        objects.append(SceneObjectTruth(
            name=m.name, category=m.category or m.name, label=object_label(i), pose=world_to_cam @ pose,
            world_pose=pose, support=support, visible_fraction=float(seen.sum() / max(alone.sum(), 1)),
            n_pixels=int(mask.sum()), bbox=_bbox(mask)))
    return RenderedScene(stem=stem, rgb=rgb, depth=depth, labels=labels, cam_pose=cam, intrinsics=intr,
                         objects=objects)


def scene_groundtruth(scene: RenderedScene) -> dict:
    """The scene's entry of ``groundtruth.json`` (docs/groundtruth.md, extended in docs/render.md)."""
    objs = []
    for o in scene.objects:
        if o.n_pixels == 0:
            continue  # not in view at all: nothing to find
        entry = {"name": o.name, "category": o.category, "mask_labels": [o.label],
                 "visibility": o.visibility, "support": o.support,
                 "visible_fraction": round(o.visible_fraction, 4), "n_pixels": o.n_pixels}
        if o.bbox is not None:
            entry["bbox"] = list(o.bbox)
        entry.update(bop_pose(o.pose))  # cam_R_m2c, cam_t_m2c (mm) and the 4 x 4 pose (m)
        objs.append(entry)
    return {"objects": objs, "table_labels": [TABLE_LABEL],
            "cam_pose_world": [[round(float(x), 9) for x in row] for row in scene.cam_pose]}


def write_scene(scene: RenderedScene, out: Path) -> Path:
    """Write one scene's PCD and PNGs (layout: module doc); returns the PCD path."""
    from kinrec.io.pcd import write_pcd

    frame = organised_frame(scene.rgb, scene.depth, scene.intrinsics, labels=scene.labels)
    pcd = out / f"{scene.stem}.pcd"
    write_pcd(pcd, frame)
    rgbd = out / "rgbd"
    rgbd.mkdir(exist_ok=True)
    write_rgbd_view(rgbd / scene.stem, scene.rgb, scene.depth, scene.labels.astype(np.uint16))
    return pcd


def render_scenes(meshes: list[MeshModel], out: str | Path, *, count: int = 10, clutter: str = "low",
                  seed: int = 0, intrinsics: Intrinsics | None = None, noise: str = "kinect",
                  config: SceneConfig | None = None, noise_model: KinectNoise | None = None,
                  progress: Callable[[int], None] | None = None) -> Path:
    """Render ``count`` scenes of ``meshes`` into ``out`` (layout: module doc); returns the
    ``groundtruth.json`` path. Scene i is laid out and photographed with seed (seed, i).

    Raises ``InputError`` for an unknown clutter or noise name, no meshes, or a folder that cannot
    be written.
    """
    from dataclasses import replace

    if clutter not in CLUTTER_LEVELS:
        raise InputError(f"--clutter must be low or high, not {clutter!r}")
    if noise not in ("kinect", "none"):
        raise InputError(f"--noise must be kinect or none, not {noise!r}")
    if not meshes:
        raise InputError("a scene needs at least one object (--objects)")
    if count < 1:
        raise InputError(f"--count must be at least 1, got {count}")
    names = [m.name for m in meshes]
    if len(set(names)) != len(names):
        raise InputError(f"object names repeat ({', '.join(names)}): each object of a scene needs its own name")
    cfg = replace(config or SceneConfig(), clutter=clutter)
    intr = intrinsics or Intrinsics()
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "rgbd").mkdir(exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create folder ({exc.strerror or exc})", out) from None
    write_camera(out / "rgbd", intr)
    scenes = {}
    for i in range(count):
        rng = np.random.default_rng([seed, i])
        scene = render_scene(meshes, f"scene_{i:03d}", rng, config=cfg, intrinsics=intr, noise=noise,
                             noise_model=noise_model)
        write_scene(scene, out)
        scenes[scene.stem] = scene_groundtruth(scene)
        if progress:
            progress(1)
    gt = {"dataset": f"kinrec render scene (synthetic, clutter {clutter}, seed {seed}, noise {noise})",
          "label_field": "label", "pose_convention": "model -> camera; BOP cam_R_m2c row-major, cam_t_m2c mm",
          "models": {m.name: {"category": m.category, "extent_m": [round(float(x), 6) for x in m.extent]}
                     for m in meshes},
          "scenes": scenes}
    path = out / "groundtruth.json"
    write_json(path, gt)
    return path
