"""Rendering posed meshes into a pinhole camera by CPU ray casting (Open3D ``RaycastingScene``).

One ray per pixel centre, through the Kinect's pinhole model (+x right, +y down, +z forward). The
ray direction is ``R_wc [(u - cx)/fx, (v - cy)/fy, 1]`` (Open3D's ``create_rays_pinhole``), not
normalised, so the hit distance Embree returns (in units of the direction's length) *is* the depth
along the optical axis: exact to float precision, with no z-buffer quantisation. Colour is the
barycentric interpolation of the hit triangle's vertex colours, or its texture sampled (bilinear)
at the interpolated UV; a Lambertian factor with a headlight plus an ambient term shades it mildly.
Instance ids are the index of the hit mesh + 1 (0 = nothing hit).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from kinrec.frame import Intrinsics
from kinrec.geometry import rigid_inverse
from kinrec.render.mesh import DEFAULT_GREY, MeshModel

AMBIENT = 0.55  # shading = AMBIENT + (1 - AMBIENT) |cos(incidence)|: a mild headlight, colours stay near the print


@dataclass(frozen=True)
class PlacedMesh:
    """A mesh at a pose in the world: ``pose`` (4, 4) float64 maps model -> world coordinates."""

    mesh: MeshModel
    pose: np.ndarray


@dataclass(frozen=True)
class RenderResult:
    """One rendered image set, on the camera's pixel grid.

    Attributes:
        depth: (H, W) float32 metres along the optical axis, 0 where no surface was hit.
        rgb: (H, W, 3) uint8.
        instance: (H, W) int32: 1 + index of the mesh seen at the pixel, 0 for none.
        cos_incidence: (H, W) float32 |cos| of the angle between the ray and the surface normal
            (1 = facing the camera, 0 = grazing); 0 where nothing was hit.
        intrinsics: the camera.
    """

    depth: np.ndarray
    rgb: np.ndarray
    instance: np.ndarray
    cos_incidence: np.ndarray
    intrinsics: Intrinsics


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, 0.0, 1.0)) -> np.ndarray:
    """(4, 4) float64 camera -> world pose of a camera at ``eye`` looking at ``target``.

    Camera axes as the Kinect's: +z towards the target, +y down in the image (world ``up`` appears
    up), +x right.
    """
    eye, target, up = (np.asarray(a, dtype=np.float64) for a in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:  # looking straight along up: any x will do
        x = np.cross(z, [0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, y, z, eye
    return pose


def pixel_rays(intrinsics: Intrinsics) -> np.ndarray:
    """(H, W, 3) float32 camera-frame directions ((u - cx)/fx, (v - cy)/fy, 1) of pixel centres."""
    w, h = intrinsics.width, intrinsics.height
    u = (np.arange(w, dtype=np.float64) - intrinsics.cx) / intrinsics.fx
    v = (np.arange(h, dtype=np.float64) - intrinsics.cy) / intrinsics.fy
    d = np.empty((h, w, 3), dtype=np.float32)
    d[..., 0] = u[None, :]
    d[..., 1] = v[:, None]
    d[..., 2] = 1.0
    return d


class MeshScene:
    """A set of posed meshes, ray-cast from any camera (the BVH is built once, on first render).

    All meshes go into one Open3D geometry (one BVH); a per-triangle table gives the instance and
    the colour source of each hit.
    """

    def __init__(self, placed: list[PlacedMesh]) -> None:
        if not placed:
            raise ValueError("a scene needs at least one mesh")
        self.placed = list(placed)
        verts, tris, owner = [], [], []
        corner_colors, corner_uvs, tex_id = [], [], []
        self.textures: list[np.ndarray] = []
        offset = 0
        for k, pm in enumerate(placed):
            m, pose = pm.mesh, np.asarray(pm.pose, dtype=np.float64)
            verts.append(m.vertices @ pose[:3, :3].T + pose[:3, 3])
            tris.append(m.triangles + offset)
            offset += len(m.vertices)
            owner.append(np.full(len(m.triangles), k, dtype=np.int32))
            if m.texture is not None:
                self.textures.append(m.texture)
                tex_id.append(np.full(len(m.triangles), len(self.textures) - 1, dtype=np.int32))
                corner_uvs.append(m.triangle_uvs)
                corner_colors.append(np.zeros((len(m.triangles), 3, 3), dtype=np.float32))
            else:
                cc = m.corner_colors()
                if cc is None:
                    cc = np.broadcast_to(np.float32(DEFAULT_GREY), (len(m.triangles), 3, 3))
                corner_colors.append(cc)
                tex_id.append(np.full(len(m.triangles), -1, dtype=np.int32))
                corner_uvs.append(np.zeros((len(m.triangles), 3, 2), dtype=np.float32))
        self.vertices = np.concatenate(verts).astype(np.float32)
        self.triangles = np.concatenate(tris).astype(np.uint32)
        self.owner = np.concatenate(owner)
        self.corner_colors = np.concatenate(corner_colors).astype(np.float32)
        self.corner_uvs = np.concatenate(corner_uvs).astype(np.float32)
        self.texture_of = np.concatenate(tex_id)
        # Triangles whose three corners share one colour need no interpolation (source -3).
        uniform = (self.texture_of < 0) & (np.ptp(self.corner_colors, axis=1).max(axis=1) == 0)
        self.texture_of[uniform] = -3
        self.flat_colors = np.ascontiguousarray(self.corner_colors[:, 0])
        self._scene = None

    def _raycasting_scene(self):  # noqa: ANN202 - open3d.t.geometry.RaycastingScene
        if self._scene is None:
            import open3d as o3d

            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(o3d.core.Tensor(self.vertices), o3d.core.Tensor(self.triangles))
            self._scene = scene
        return self._scene

    def render(self, cam_pose: np.ndarray, intrinsics: Intrinsics | None = None) -> RenderResult:
        """Ray-cast the scene from a camera.

        Args:
            cam_pose: (4, 4) camera -> world transform (``look_at``), Kinect axes.
            intrinsics: the pinhole camera (default Kinect v1 at 640 x 480).

        Returns a ``RenderResult`` (depth exact along the optical axis, see the module doc).
        """
        import open3d as o3d

        intr = intrinsics or Intrinsics()
        cam_pose = np.asarray(cam_pose, dtype=np.float64)
        h, w = intr.height, intr.width
        # Open3D puts pixel u's centre at u + 0.5; kinrec (and depth_to_points) at u: shift c by 0.5.
        k = np.array([[intr.fx, 0.0, intr.cx + 0.5], [0.0, intr.fy, intr.cy + 0.5], [0.0, 0.0, 1.0]])
        rays_t = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
            o3d.core.Tensor(k), o3d.core.Tensor(rigid_inverse(cam_pose)), w, h)
        ans = self._raycasting_scene().cast_rays(rays_t)
        n = h * w
        t_hit = ans["t_hit"].numpy().reshape(n)
        hit = np.isfinite(t_hit)
        miss = ~hit
        # Full-image arrays (misses point at triangle 0 and are masked): views and table scenes hit
        # on most pixels, so gathering by a hit index first would cost more than it saves.
        prim = np.where(hit, ans["primitive_ids"].numpy().reshape(n), 0).astype(np.int64)
        bary = ans["primitive_uvs"].numpy().reshape(n, 2)
        depth = np.where(hit, t_hit, np.float32(0.0))
        instance = self.owner[prim] + 1
        instance[miss] = 0
        source = self.texture_of[prim]
        source[miss] = -2
        color = np.zeros((n, 3), dtype=np.float32)  # misses stay black
        idx = np.flatnonzero(source == -3)
        if len(idx):
            color[idx] = self.flat_colors[prim[idx]]
        idx = np.flatnonzero(source == -1)
        if len(idx):
            cc, b0, b1, b2 = self.corner_colors[prim[idx]], *_barycentric(bary[idx])
            color[idx] = cc[:, 0] * b0 + cc[:, 1] * b1 + cc[:, 2] * b2
        for k, image in enumerate(self.textures):
            idx = np.flatnonzero(source == k)
            if len(idx):
                uv, b0, b1, b2 = self.corner_uvs[prim[idx]], *_barycentric(bary[idx])
                color[idx] = _sample_texture(image, uv[:, 0] * b0 + uv[:, 1] * b1 + uv[:, 2] * b2)
        normals = ans["primitive_normals"].numpy().reshape(n, 3)
        dirs = rays_t.numpy().reshape(n, 6)[:, 3:]
        cos_inc = np.einsum("ij,ij->i", normals, dirs)
        np.abs(cos_inc, out=cos_inc)
        cos_inc *= _inverse_ray_lengths(intr).reshape(n)
        cos_inc[miss] = 0.0
        shade = cos_inc * np.float32((1.0 - AMBIENT) * 255.0)
        shade += np.float32(AMBIENT * 255.0 + 0.5)  # + 0.5: round when truncating to uint8 below
        color *= shade[:, None]
        np.clip(color, 0, 255, out=color)
        rgb = color.astype(np.uint8)
        cos_img = cos_inc
        return RenderResult(depth=depth.reshape(h, w), rgb=rgb.reshape(h, w, 3),
                            instance=instance.reshape(h, w), cos_incidence=cos_img.reshape(h, w),
                            intrinsics=intr)


def _barycentric(uv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(b0, b1, b2), each (N, 1), from Embree's (u, v): hit = (1 - u - v) v0 + u v1 + v v2."""
    b1, b2 = uv[:, 0:1], uv[:, 1:2]
    return 1.0 - b1 - b2, b1, b2


@lru_cache(maxsize=8)
def _inverse_ray_lengths(intrinsics: Intrinsics) -> np.ndarray:
    """(H, W) float32 1 / |pixel ray|: a rotation keeps the length, so one table serves every pose."""
    return (1.0 / np.linalg.norm(pixel_rays(intrinsics), axis=2)).astype(np.float32)


def _sample_texture(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(N, 3) float32 RGB in [0, 1]: bilinear lookup (OpenCV ``remap``, wrapping) of (N, 2) UVs,
    u along the image's columns, v along its rows from the top row, as Open3D stores textures."""
    th, tw = image.shape[:2]
    n = len(uv)
    cols = 1024  # remap wants maps smaller than 32767 in each direction
    rows = max(1, -(-n // cols))
    maps = np.zeros((2, rows * cols), dtype=np.float32)
    maps[0, :n] = np.mod(uv[:, 0], 1.0) * tw - 0.5
    maps[1, :n] = np.mod(uv[:, 1], 1.0) * th - 0.5
    out = cv2.remap(image, maps[0].reshape(rows, cols), maps[1].reshape(rows, cols), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_WRAP)
    return out.reshape(-1, 3)[:n].astype(np.float32) * np.float32(1.0 / 255.0)


def render_placed(placed: list[PlacedMesh], cam_pose: np.ndarray, intrinsics: Intrinsics | None = None
                  ) -> RenderResult:
    """Ray-cast posed meshes once (``MeshScene(placed).render``)."""
    return MeshScene(placed).render(cam_pose, intrinsics)
