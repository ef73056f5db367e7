"""Written view sets and scenes: readable by kinrec's own readers, poses that put the model where the
pixels are, layouts without overlap, ground truth the evaluator accepts."""

from __future__ import annotations

import json

import numpy as np
import open3d as o3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.errors import InputError
from kinrec.frame import Intrinsics
from kinrec.geometry import rigid_inverse, transform_points
from kinrec.io import read_pcd, read_rgbd
from kinrec.io.datasets import iter_view_sources
from kinrec.io.groundtruth import gt_objects, load_groundtruth
from kinrec.render.mesh import load_mesh
from kinrec.render.models import PARAMETRIC_MODELS, parametric_model
from kinrec.render.output import bop_pose, pose_from_bop
from kinrec.render.scenes import SceneConfig, feasible_distances, frame_camera, place_objects, render_scenes
from kinrec.render.views import render_views, ring_viewpoints

SMALL = Intrinsics().scaled(320, 240)


def _box_distance(points: np.ndarray, size=(0.09, 0.06, 0.20)) -> np.ndarray:  # noqa: ANN001
    half = np.array(size) / 2
    q = np.abs(points - [0, 0, half[2]]) - half
    outside = np.linalg.norm(np.maximum(q, 0), axis=1)
    return outside + np.minimum(q.max(axis=1), 0) * -1  # |distance| inside too


@pytest.mark.parametrize("name", list(PARAMETRIC_MODELS))
def test_parametric_models_stand_on_the_table_with_colours(name):
    m = parametric_model(name)
    assert m.vertices[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    assert 0.02 < m.height < 0.3 and m.vertex_colors is not None
    assert len(np.unique(np.round(m.vertex_colors, 3), axis=0)) >= 2  # a print, not one colour
    assert m.symmetries[0] == pytest.approx(np.eye(4))


def test_unknown_model_name_lists_the_built_ins():
    with pytest.raises(InputError, match="box, can, mug"):
        parametric_model("teapot")


def test_mesh_file_round_trip_and_bad_files(tmp_path):
    can = parametric_model("can")
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(can.vertices * 1000),
                                     o3d.utility.Vector3iVector(can.triangles))
    mesh.vertex_colors = o3d.utility.Vector3dVector(can.vertex_colors.astype(np.float64))
    o3d.io.write_triangle_mesh(str(tmp_path / "can.ply"), mesh)
    loaded = load_mesh(tmp_path / "can.ply", scale=0.001)
    assert loaded.name == "can" and np.allclose(loaded.vertices, can.vertices, atol=1e-6)
    assert np.allclose(loaded.vertex_colors, can.vertex_colors, atol=1 / 255)
    (tmp_path / "empty.ply").write_text("ply\nformat ascii 1.0\nelement vertex 0\nend_header\n")
    with pytest.raises(InputError, match="no triangles"):
        load_mesh(tmp_path / "empty.ply")
    with pytest.raises(InputError, match="not a mesh file"):
        load_mesh(tmp_path / "can.txt") if (tmp_path / "can.txt").write_text("x") else None


def test_rings_split_views_over_elevations():
    cams = ring_viewpoints(10, (30, 60), 0.8)
    assert [c.elevation_deg for c in cams].count(30) == 5
    for c in cams:
        assert np.linalg.norm(c.cam_pose[:3, 3]) == pytest.approx(0.8)


def test_views_are_a_training_dataset_whose_poses_put_the_model_on_its_pixels(tmp_path):
    box = parametric_model("box")
    result = render_views(box, tmp_path, views=3, intrinsics=SMALL, noise="none")
    sources = iter_view_sources(tmp_path)
    assert [s.name for s in sources] == ["box"] * 3 and sources[0].category == "box"
    assert json.loads((tmp_path / "box" / "object.json").read_text())["category"] == "box"
    for stem in result.stems:
        frame = read_rgbd(tmp_path / "box" / f"{stem}_rgb.png")
        assert frame.intrinsics == SMALL
        pose_json = json.loads((tmp_path / "box" / f"{stem}_pose.json").read_text())
        pose = pose_from_bop(pose_json)
        assert np.allclose(pose, np.asarray(pose_json["pose"]), atol=1e-6)
        import cv2

        mask = cv2.imread(str(tmp_path / "box" / f"{stem}_mask.png"), cv2.IMREAD_UNCHANGED) > 0
        pts = frame.points[mask.ravel() & frame.finite_mask]
        model = transform_points(rigid_inverse(pose), pts).astype(np.float64)
        assert np.abs(_box_distance(model)).mean() < 1e-3  # depth rounded to mm, exact otherwise


def test_bop_pose_round_trip():
    t = np.eye(4)
    t[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    t[:3, 3] = [0.1, -0.2, 0.9]
    b = bop_pose(t)
    assert b["cam_t_m2c"] == [100.0, -200.0, 900.0] and len(b["cam_R_m2c"]) == 9
    assert np.allclose(pose_from_bop(b), t)


@pytest.mark.parametrize("clutter", ["low", "high"])
def test_layouts_do_not_overlap(clutter):
    meshes = [parametric_model(n) for n in PARAMETRIC_MODELS]
    for seed in range(5):
        poses = place_objects(meshes, np.random.default_rng(seed), SceneConfig(clutter=clutter))
        on_table = [(p[:2, 3], m.footprint_radius) for m, (p, s) in zip(meshes, poses) if s == "table"]
        for i, (a, ra) in enumerate(on_table):
            for b, rb in on_table[i + 1:]:
                gap = np.linalg.norm(a - b) - ra - rb
                assert gap >= (0.03 - 1e-9 if clutter == "low" else -1e-3)
        for p, s in poses:
            if s == "stacked":
                assert p[2, 3] == pytest.approx(parametric_model("book").height, abs=1e-3)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 0.6))
def test_feasible_distances_keep_every_point_in_the_depth_range(seed, spread):
    rng = np.random.default_rng(seed)
    points = rng.uniform(-spread, spread, (50, 3))
    eye_dir = rng.normal(size=3)
    eye_dir /= np.linalg.norm(eye_dir)
    lo, hi = feasible_distances(points, np.zeros(3), eye_dir, (0.5, 1.5), (0.5, 1.5))
    if lo > hi:  # none: at every distance some point is out of the depth range
        for d in np.linspace(0.5, 1.5, 101):
            depth = d - points @ eye_dir
            assert depth.min() < 0.5 + 1e-9 or depth.max() > 1.5 - 1e-9
        return
    assert 0.5 <= lo <= hi <= 1.5
    for d in (lo, hi, (lo + hi) / 2):
        depth = d - points @ eye_dir  # the camera at d eye_dir looks along -eye_dir
        assert depth.min() >= 0.5 - 1e-9 and depth.max() <= 1.5 + 1e-9
    # just outside the interval a point leaves the range (unless the distance range itself bounds it)
    if hi < 1.5 - 1e-6:
        assert (hi + 1e-6 - points @ eye_dir).max() > 1.5
    if lo > 0.5 + 1e-6:
        assert (lo - 1e-6 - points @ eye_dir).min() < 0.5


def test_scene_cameras_keep_every_object_inside_the_range_and_the_image():
    """'Cameras 0.5-1.5 m away' holds for every object point, not only for the objects' centre."""
    meshes = [parametric_model(n) for n in PARAMETRIC_MODELS]
    intr = Intrinsics()
    config = SceneConfig()
    centre_distances, far = [], []
    for seed in range(12):
        rng = np.random.default_rng(seed)
        poses = [p for p, _ in place_objects(meshes, rng, config)]
        target = np.append(np.mean([p[:2, 3] for p in poses], axis=0),
                           np.mean([p[2, 3] + m.height / 2 for m, p in zip(meshes, poses)]))
        cam = frame_camera(list(zip(meshes, poses)), target, rng, config, intr)
        centre_distances.append(np.linalg.norm(cam[:3, 3] - target))
        pts = np.concatenate([transform_points(p, m.vertices) for m, p in zip(meshes, poses)])
        local = transform_points(rigid_inverse(cam), pts).astype(np.float64)
        assert local[:, 2].min() >= 0.5 - 1e-6 and local[:, 2].max() <= 1.5 + 1e-6
        uv = intr.project(local)
        assert (uv >= -1).all() and (uv[:, 0] <= intr.width).all() and (uv[:, 1] <= intr.height).all()
        far.append(local[:, 2].max())
    assert 0.5 <= min(centre_distances) and max(centre_distances) <= 1.5
    assert max(far) > 1.3  # the far end of the range is used, not only near cameras
    # without the bound the same draws put objects beyond 1.5 m (what the first round's scenes did)
    unbounded = SceneConfig(far_limit=np.inf)
    beyond = 0
    for seed in range(12):
        rng = np.random.default_rng(seed)
        poses = [p for p, _ in place_objects(meshes, rng, unbounded)]
        target = np.append(np.mean([p[:2, 3] for p in poses], axis=0), 0.08)
        cam = frame_camera(list(zip(meshes, poses)), target, rng, unbounded, intr)
        pts = np.concatenate([transform_points(p, m.vertices) for m, p in zip(meshes, poses)])
        beyond += transform_points(rigid_inverse(cam), pts)[:, 2].max() > 1.5
    assert beyond > 0


def test_scenes_ground_truth_is_read_by_evaluate(tmp_path):
    meshes = [parametric_model(n) for n in ("box", "can", "book")]
    gt_path = render_scenes(meshes, tmp_path, count=2, clutter="high", seed=3, intrinsics=SMALL, noise="none")
    gt = load_groundtruth(gt_path)
    assert sorted(gt.scenes) == ["scene_000", "scene_001"]
    for stem, scene in gt.scenes.items():
        frame = read_pcd(tmp_path / f"{stem}.pcd")
        assert frame.shape == (240, 320) and frame.labels is not None
        located = gt_objects(frame, scene)
        assert located and all(o.n_points > 0 for o in located)
        for obj in located:
            if obj.name != "box":
                continue
            model = transform_points(rigid_inverse(obj.pose), frame.points[obj.indices]).astype(np.float64)
            assert np.abs(_box_distance(model)).mean() < 1.5e-3
            entry = next(e for e in json.loads(gt_path.read_text())["scenes"][stem]["objects"] if e["name"] == "box")
            assert np.allclose(pose_from_bop(entry), obj.pose, atol=1e-6)
        assert (tmp_path / "rgbd" / f"{stem}_rgb.png").is_file()
    with pytest.raises(InputError, match="clutter"):
        render_scenes(meshes, tmp_path, clutter="medium")


def test_textured_obj_is_rendered_with_its_texture(tmp_path):
    from kinrec.render.raycast import MeshScene, PlacedMesh, look_at

    box = o3d.geometry.TriangleMesh.create_box(0.1, 0.1, 0.1, create_uv_map=True)
    texture = np.zeros((64, 64, 3), np.uint8)
    texture[:32], texture[32:] = (255, 0, 0), (0, 0, 255)
    box.textures = [o3d.geometry.Image(texture)]
    box.triangle_material_ids = o3d.utility.IntVector([0] * len(box.triangles))
    o3d.io.write_triangle_mesh(str(tmp_path / "box.obj"), box)
    mesh = load_mesh(tmp_path / "box.obj")
    assert mesh.texture is not None and mesh.triangle_uvs is not None
    r = MeshScene([PlacedMesh(mesh, np.eye(4))]).render(look_at([0.3, 0.25, 0.35], [0.05, 0.05, 0.05]), SMALL)
    seen = r.rgb[r.instance > 0].astype(int)
    red = (seen[:, 0] > 100) & (seen[:, 2] < 30)
    blue = (seen[:, 2] > 100) & (seen[:, 0] < 30)
    assert red.mean() > 0.1 and blue.mean() > 0.1 and (red | blue).mean() > 0.9
