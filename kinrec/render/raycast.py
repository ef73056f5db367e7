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

from kinrec.allocator import retain_freed_memory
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
        self.instance_of = self.owner + 1  # the instance id a hit on each triangle writes
        self.has_interpolated = bool((self.texture_of != -3).any())  # else no hit needs barycentrics
        self._scene = None

    def build(self) -> None:
        """Build the BVH now (else on the first render): threads rendering one scene share it."""
        self._raycasting_scene()

    def _raycasting_scene(self):  # noqa: ANN202 - open3d.t.geometry.RaycastingScene
        if self._scene is None:
            import open3d as o3d

            retain_freed_memory()  # before the first of many renders

            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(o3d.core.Tensor(self.vertices), o3d.core.Tensor(self.triangles))
            self._scene = scene
        return self._scene

    def render(self, cam_pose: np.ndarray, intrinsics: Intrinsics | None = None, *, ray_threads: int = 0
               ) -> RenderResult:
        """Ray-cast the scene from a camera.

        Args:
            cam_pose: (4, 4) camera -> world transform (``look_at``), Kinect axes.
            intrinsics: the pinhole camera (default Kinect v1 at 640 x 480).
            ray_threads: Embree threads casting the rays (0: every core); 1 when several views
                render at once on threads, so that they do not oversubscribe the cores.

        Returns a ``RenderResult`` (depth exact along the optical axis, see the module doc).
        """
        import open3d as o3d

        intr = intrinsics or Intrinsics()
        cam_pose = np.asarray(cam_pose, dtype=np.float64)
        h, w = intr.height, intr.width
        depth = np.zeros((h, w), dtype=np.float32)
        rgb = np.zeros((h, w, 3), dtype=np.uint8)  # misses stay black
        instance = np.zeros((h, w), dtype=np.int32)
        cos_inc = np.zeros((h, w), dtype=np.float32)
        # Rays only where the scene can be: the pixel rectangle holding every projected vertex
        # (perspective maps each triangle onto the triangle of its projected corners); the rays
        # outside it could only miss. A view of one object on its turntable needs about a third.
        u0, v0, u1, v1 = self._pixel_window(cam_pose, intr)
        if u1 <= u0 or v1 <= v0:
            return RenderResult(depth=depth, rgb=rgb, instance=instance, cos_incidence=cos_inc, intrinsics=intr)
        ww, hh = u1 - u0, v1 - v0
        # Open3D puts pixel u's centre at u + 0.5; kinrec (and depth_to_points) at u: shift c by 0.5,
        # and by the window's corner.
        k = np.array([[intr.fx, 0.0, intr.cx + 0.5 - u0], [0.0, intr.fy, intr.cy + 0.5 - v0], [0.0, 0.0, 1.0]])
        rays_t = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
            o3d.core.Tensor(k), o3d.core.Tensor(rigid_inverse(cam_pose)), ww, hh)
        ans = self._raycasting_scene().cast_rays(rays_t, nthreads=ray_threads)
        n = hh * ww
        t_hit = ans["t_hit"].numpy().reshape(n)
        # Everything below runs on the hit pixels only (gathered once, with np.take: several times
        # faster than fancy indexing), then is scattered into images that start as "nothing hit".
        hit = np.flatnonzero(np.isfinite(t_hit))
        prim = np.take(ans["primitive_ids"].numpy().reshape(n), hit)
        depth_w = np.zeros(n, dtype=np.float32)
        np.put(depth_w, hit, np.take(t_hit, hit))
        instance_w = np.zeros(n, dtype=np.int32)
        np.put(instance_w, hit, np.take(self.instance_of, prim))
        # Every hit starts with its triangle's first corner colour, right for one-colour triangles
        # (nearly all: prints are drawn with vertex colours); the rest are interpolated or textured.
        color = np.take(self.flat_colors, prim, axis=0)
        if self.has_interpolated:
            source = np.take(self.texture_of, prim)
            uvs = ans["primitive_uvs"].numpy().reshape(n, 2)
            sel = np.flatnonzero(source == -1)
            if len(sel):
                bary = np.take(uvs, hit[sel], axis=0)
                cc, b0, b1, b2 = np.take(self.corner_colors, prim[sel], axis=0), *_barycentric(bary)
                color[sel] = cc[:, 0] * b0 + cc[:, 1] * b1 + cc[:, 2] * b2
            for k, image in enumerate(self.textures):
                sel = np.flatnonzero(source == k)
                if len(sel):
                    bary = np.take(uvs, hit[sel], axis=0)
                    uv, b0, b1, b2 = np.take(self.corner_uvs, prim[sel], axis=0), *_barycentric(bary)
                    color[sel] = _sample_texture(image, uv[:, 0] * b0 + uv[:, 1] * b1 + uv[:, 2] * b2)
        normals = np.take(ans["primitive_normals"].numpy().reshape(n, 3), hit, axis=0)
        dirs = np.take(rays_t.numpy().reshape(n, 6)[:, 3:], hit, axis=0)
        cos_hit = np.einsum("ij,ij->i", normals, dirs)
        np.abs(cos_hit, out=cos_hit)
        cos_hit *= np.take(_inverse_ray_lengths(intr)[v0:v1, u0:u1].ravel(), hit)
        shade = cos_hit * np.float32((1.0 - AMBIENT) * 255.0)
        shade += np.float32(AMBIENT * 255.0 + 0.5)  # + 0.5: round when truncating to uint8 below
        color *= shade[:, None]
        np.clip(color, 0, 255, out=color)
        rgb_w = np.zeros(n, dtype="V3")  # one 3-byte pixel per element: a faster scatter
        rgb_w[hit] = color.astype(np.uint8).view("V3").ravel()
        cos_w = np.zeros(n, dtype=np.float32)
        np.put(cos_w, hit, cos_hit)
        depth[v0:v1, u0:u1] = depth_w.reshape(hh, ww)
        rgb[v0:v1, u0:u1] = rgb_w.view(np.uint8).reshape(hh, ww, 3)
        instance[v0:v1, u0:u1] = instance_w.reshape(hh, ww)
        cos_inc[v0:v1, u0:u1] = cos_w.reshape(hh, ww)
        return RenderResult(depth=depth, rgb=rgb, instance=instance, cos_incidence=cos_inc, intrinsics=intr)

    def _pixel_window(self, cam_pose: np.ndarray, intr: Intrinsics) -> tuple[int, int, int, int]:
        """(u0, v0, u1, v1): pixels [u0, u1) x [v0, v1) hold every vertex's projection (1 px margin);
        the whole image when a vertex is not in front of the camera."""
        local = (self.vertices - cam_pose[:3, 3]) @ cam_pose[:3, :3]  # world -> camera: R^T (p - t)
        z = local[:, 2]
        if not z.min() > 1e-6:
            return 0, 0, intr.width, intr.height
        u = local[:, 0] / z * intr.fx + intr.cx
        v = local[:, 1] / z * intr.fy + intr.cy
        u0, u1 = max(0, int(np.floor(u.min())) - 1), min(intr.width, int(np.ceil(u.max())) + 2)
        v0, v1 = max(0, int(np.floor(v.min())) - 1), min(intr.height, int(np.ceil(v.max())) + 2)
        return u0, v0, u1, v1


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
