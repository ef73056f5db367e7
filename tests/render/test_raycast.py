"""The renderer against geometry computed by hand: a cube of known size, a plane at a known depth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.path import Path
from scipy.spatial import ConvexHull

from kinrec.frame import Intrinsics
from kinrec.geometry import rigid_inverse, transform_points
from kinrec.io.rgbd import depth_to_points
from kinrec.render.mesh import MeshModel
from kinrec.render.models import grid_box
from kinrec.render.raycast import AMBIENT, MeshScene, PlacedMesh, look_at

SIDE = 0.1


def _cube() -> MeshModel:
    v, t, c = grid_box((SIDE, SIDE, SIDE), lambda face, s, t: np.tile([0.2 + 0.1 * face, 0.5, 0.8], (len(s), 1)),
                       step=0.05)
    return MeshModel("cube", v, t, c)


def _pose(rx: float, ry: float, rz: float, t) -> np.ndarray:  # noqa: ANN001
    out = np.eye(4)
    out[:3, :3] = cv2.Rodrigues(np.array([rx, ry, rz], dtype=np.float64))[0]
    out[:3, 3] = t
    return out


def _cube_distance(points_model: np.ndarray) -> np.ndarray:
    """Distance of points to the surface of the cube [-a, a] x [-a, a] x [0, 2a] (outside or on it)."""
    a = SIDE / 2
    q = np.abs(points_model - [0, 0, a])
    return np.abs(q.max(axis=1) - a)


CAMERA = np.eye(4)  # camera at the origin looking along +z: world = camera frame


@pytest.mark.parametrize("pose", [_pose(0.3, -0.5, 0.2, (0.05, -0.02, 0.7)), _pose(1.1, 0.4, -2.0, (-0.1, 0.08, 1.2))])
def test_cube_depth_backprojects_onto_the_cube(pose):
    r = MeshScene([PlacedMesh(_cube(), pose)]).render(CAMERA)
    points = depth_to_points(np.where(r.depth > 0, r.depth, np.nan), r.intrinsics)
    points = points[np.isfinite(points[:, 2])]
    assert len(points) > 1000
    model = transform_points(rigid_inverse(pose), points).astype(np.float64)
    err = _cube_distance(model)
    assert err.mean() < 1e-3  # the acceptance bar: < 1 mm
    assert err.mean() < 1e-5  # in fact exact to float precision (no z-buffer)
    assert (r.instance > 0).sum() == len(points)


@pytest.mark.parametrize("pose", [_pose(0.3, -0.5, 0.2, (0.05, -0.02, 0.7)), _pose(2.5, 0.1, 0.9, (0.0, 0.05, 0.9))])
def test_cube_mask_matches_its_projected_silhouette(pose):
    intr = Intrinsics()
    r = MeshScene([PlacedMesh(_cube(), pose)]).render(CAMERA, intr)
    a = SIDE / 2
    corners = np.array([[x, y, z] for x in (-a, a) for y in (-a, a) for z in (0, SIDE)])
    uv = intr.project(transform_points(pose, corners))
    hull = ConvexHull(uv)
    # the pixels whose centres (u, v) -- kinrec's pinhole puts pixel u's centre at u -- are inside
    vv, uu = np.mgrid[0:intr.height, 0:intr.width]
    sil = Path(uv[hull.vertices]).contains_points(np.stack([uu.ravel(), vv.ravel()], 1)).reshape(vv.shape)
    mask = r.instance > 0
    iou = (mask & sil).sum() / (mask | sil).sum()
    assert iou >= 0.99


def test_colour_is_the_vertex_colour_and_ids_name_the_mesh():
    cube = _cube()
    near = PlacedMesh(cube, _pose(0, 0, 0, (-0.1, 0, 0.6)))
    far = PlacedMesh(cube, _pose(0, 0, 0, (0.1, 0, 0.9)))
    r = MeshScene([near, far]).render(CAMERA)
    assert set(np.unique(r.instance)) == {0, 1, 2}
    # the face towards the camera is the bottom face (-z of the model is towards the camera): face 4
    u, v = np.rint(Intrinsics().project(np.array([[-0.1, 0.0, 0.6]]))[0]).astype(int)
    seen = r.rgb[v, u].astype(float)
    shade = AMBIENT + (1 - AMBIENT) * r.cos_incidence[v, u]
    expected = np.array([0.2 + 0.1 * 4, 0.5, 0.8]) * 255 * shade
    assert r.instance[v, u] == 1
    assert np.abs(seen - expected).max() <= 1


@settings(max_examples=20, deadline=None)
@given(st.floats(0.4, 3.0), st.floats(-np.pi, np.pi), st.floats(-0.3, 0.3))
def test_a_fronto_parallel_plane_has_constant_depth(distance, roll, shift):
    plane = MeshModel("plane", np.array([[-5, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0]], dtype=float),
                      np.array([[0, 1, 2], [0, 2, 3]]), np.full((4, 3), 0.5))
    pose = _pose(np.pi, 0, 0, (shift, 0, distance))  # the plane z = distance, facing the camera
    cam = _pose(0, 0, roll, (0, 0, 0))  # rolling the camera about its axis changes nothing
    intr = Intrinsics().scaled(80, 60)
    r = MeshScene([PlacedMesh(plane, pose)]).render(cam, intr)
    assert np.allclose(r.depth, distance, rtol=1e-5)
    assert np.allclose(r.cos_incidence[30, 40], 1.0, atol=1e-4)


def test_look_at_points_the_optical_axis_at_the_target():
    eye, target = np.array([0.5, -0.3, 0.8]), np.array([0.0, 0.1, 0.05])
    pose = look_at(eye, target)
    assert np.allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3))
    assert np.linalg.det(pose[:3, :3]) == pytest.approx(1.0)
    in_cam = transform_points(rigid_inverse(pose), target[None])[0]
    assert np.allclose(in_cam[:2], 0, atol=1e-6) and in_cam[2] > 0
    assert pose[:3, 1] @ [0, 0, 1] < 0  # image +y (down) points away from world up


@settings(max_examples=15, deadline=None)
@given(st.floats(-0.5, 0.5), st.floats(-0.35, 0.35), st.floats(0.3, 2.0), st.floats(-np.pi, np.pi))
def test_rays_outside_the_projected_window_would_all_miss(x, y, z, angle):
    """The window of rays cast (every vertex's projection) loses nothing a full-image cast sees,
    objects partly out of the image included."""
    intr = Intrinsics().scaled(160, 120)
    scene = MeshScene([PlacedMesh(_cube(), _pose(angle, 0.5 * angle, 0.3, (x, y, z)))])
    windowed = scene.render(CAMERA, intr)
    full_window = scene._pixel_window  # noqa: SLF001 - the optimisation under test
    scene._pixel_window = lambda cam, k: (0, 0, k.width, k.height)
    full = scene.render(CAMERA, intr)
    scene._pixel_window = full_window
    # The windowed rays differ from the full image's in the last float bit (~1e-7 m, up to ~1e-6 m
    # on surfaces seen edge-on), so a ray grazing the silhouette may flip between hit and miss:
    # allow that on silhouette pixels only, and nowhere inside.
    differ = windowed.instance != full.instance
    padded = np.pad(full.instance, 1, mode="edge")
    on_silhouette = np.zeros_like(differ)
    for dv, du in ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)):
        shifted = padded[1 + dv:1 + dv + differ.shape[0], 1 + du:1 + du + differ.shape[1]]
        on_silhouette |= shifted != full.instance
    assert not (differ & ~on_silhouette).any()
    assert differ.sum() <= 3
    same = ~differ
    assert np.allclose(windowed.depth[same], full.depth[same], rtol=0, atol=2e-5)
    assert np.abs(windowed.rgb.astype(int)[same] - full.rgb[same]).max(initial=0) <= 1
