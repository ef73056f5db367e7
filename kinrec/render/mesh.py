"""The triangle mesh the renderer draws, and loading one from PLY / OBJ / STL / GLB files.

A ``MeshModel`` is plain arrays (vertices, triangles, per-vertex colours or a texture with
per-corner UVs), so rendering needs no Open3D object beyond the ray-casting scene. Model frame:
metres, +z up, the object standing on the plane z = 0 (the parametric models are built so; a
loaded mesh is kept as its file gives it unless ``rest_on_base``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from kinrec.errors import InputError

MESH_SUFFIXES = (".ply", ".obj", ".stl", ".glb", ".gltf", ".off")
DEFAULT_GREY = (0.7, 0.7, 0.7)


@dataclass(frozen=True)
class MeshModel:
    """A coloured triangle mesh in its own model frame.

    Attributes:
        name: the object's name (folder name of its views, ground-truth ``name``).
        vertices: (V, 3) float64 metres.
        triangles: (T, 3) int32 vertex indices, counter-clockwise seen from outside.
        vertex_colors: (V, 3) float32 RGB in [0, 1], or None (then ``texture`` or grey).
        triangle_uvs: (T, 3, 2) float32 texture coordinates of each triangle corner, or None.
        texture: (H, W, 3) uint8 RGB image sampled at ``triangle_uvs``, or None.
        category: geometric class (box, can, mug, ...), written to ``object.json`` and ground truth.
        color: colour class, or "".
        symmetries: (S, 4, 4) float64 model-frame transforms leaving the shape unchanged (identity
            first): for the pose metrics MSSD/MSPD (BOP's symmetry sets). Continuous symmetries are
            sampled (e.g. every 5 degrees about z for a can).
    """

    name: str
    vertices: np.ndarray
    triangles: np.ndarray
    vertex_colors: np.ndarray | None = None
    triangle_uvs: np.ndarray | None = None
    texture: np.ndarray | None = None
    category: str = ""
    color: str = ""
    symmetries: np.ndarray = field(default_factory=lambda: np.eye(4)[None], compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "vertices", np.ascontiguousarray(self.vertices, dtype=np.float64).reshape(-1, 3))
        object.__setattr__(self, "triangles", np.ascontiguousarray(self.triangles, dtype=np.int32).reshape(-1, 3))
        if self.vertex_colors is not None:
            colors = np.ascontiguousarray(self.vertex_colors, dtype=np.float32).reshape(-1, 3)
            if len(colors) != len(self.vertices):
                raise ValueError(f"{len(colors)} vertex colours for {len(self.vertices)} vertices")
            object.__setattr__(self, "vertex_colors", colors)
        if (self.triangle_uvs is None) != (self.texture is None):
            raise ValueError("triangle_uvs and texture go together")
        if self.triangle_uvs is not None:
            uvs = np.ascontiguousarray(self.triangle_uvs, dtype=np.float32).reshape(-1, 3, 2)
            if len(uvs) != len(self.triangles):
                raise ValueError(f"{len(uvs)} triangle UV sets for {len(self.triangles)} triangles")
            object.__setattr__(self, "triangle_uvs", uvs)

    @property
    def extent(self) -> np.ndarray:
        """(3,) float64 size of the axis-aligned bounding box (m)."""
        return self.vertices.max(axis=0) - self.vertices.min(axis=0)

    @property
    def height(self) -> float:
        """Top of the model above the model frame's z = 0 (m): where a stacked object rests."""
        return float(self.vertices[:, 2].max())

    @property
    def footprint_radius(self) -> float:
        """Radius (m) of the smallest circle about the z axis holding the model's x, y extent."""
        return float(np.linalg.norm(self.vertices[:, :2], axis=1).max())

    def corner_colors(self) -> np.ndarray | None:
        """(T, 3, 3) float32 colour of each triangle corner from ``vertex_colors``, or None."""
        return None if self.vertex_colors is None else self.vertex_colors[self.triangles]

    def sample_points(self, n: int = 2000, seed: int = 0) -> np.ndarray:
        """(n, 3) float64 points uniformly on the surface (area-weighted), for the pose metrics."""
        v = self.vertices[self.triangles]
        area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
        rng = np.random.default_rng(seed)
        tri = rng.choice(len(v), size=n, p=area / area.sum())
        a, b = rng.random((2, n, 1))
        flip = (a + b) > 1
        a, b = np.where(flip, 1 - a, a), np.where(flip, 1 - b, b)
        t = v[tri]
        return t[:, 0] + a * (t[:, 1] - t[:, 0]) + b * (t[:, 2] - t[:, 0])


def _from_open3d(mesh, name: str) -> MeshModel:  # noqa: ANN001 - open3d.geometry.TriangleMesh
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    triangles = np.asarray(mesh.triangles, dtype=np.int32)
    colors = np.asarray(mesh.vertex_colors, dtype=np.float32) if mesh.has_vertex_colors() else None
    uvs = texture = None
    if mesh.has_triangle_uvs() and mesh.has_textures() and len(mesh.textures):
        tex = np.asarray(mesh.textures[0])
        if tex.ndim == 3 and tex.shape[0] > 0 and tex.shape[1] > 0:
            texture = _rgb8(tex)
            uvs = np.asarray(mesh.triangle_uvs, dtype=np.float32).reshape(-1, 3, 2)
    if colors is None and texture is None:
        colors = np.tile(np.float32(DEFAULT_GREY), (len(vertices), 1))
    return MeshModel(name=name, vertices=vertices, triangles=triangles, vertex_colors=colors,
                     triangle_uvs=uvs, texture=texture)


def _rgb8(image: np.ndarray) -> np.ndarray:
    """An Open3D texture (uint8 / uint16 / float, 1-4 channels) as (H, W, 3) uint8 RGB."""
    img = np.asarray(image)
    if img.ndim == 2:
        img = img[:, :, None]
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    elif img.dtype != np.uint8:
        img = np.clip(np.asarray(img, dtype=np.float64) * 255.0, 0, 255).astype(np.uint8)
    if img.shape[2] == 1:
        img = np.repeat(img, 3, axis=2)
    return np.ascontiguousarray(img[:, :, :3])


def load_mesh(path: str | Path, *, name: str | None = None, scale: float = 1.0,
              rest_on_base: bool = False) -> MeshModel:
    """Read a mesh file (PLY, OBJ, STL, GLB/glTF, OFF) through Open3D.

    Args:
        path: the file. Textured OBJ/GLB files are read with ``o3d.io.read_triangle_model`` (their
            first textured material is kept); the rest with ``o3d.io.read_triangle_mesh``.
        name: the object's name (default: the file's stem).
        scale: multiplies the coordinates (e.g. 0.001 for a CAD model in millimetres).
        rest_on_base: move the model so its lowest point is at z = 0 and its x, y centre at 0.

    Raises ``InputError`` naming the file when it is missing, not a mesh type, or has no triangles.
    """
    import open3d as o3d

    path = Path(path)
    if not path.is_file():
        raise InputError("mesh file not found", path)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise InputError(f"not a mesh file (expected one of {', '.join(MESH_SUFFIXES)})", path)
    if not scale > 0:
        raise InputError(f"mesh scale must be positive, got {scale}", path)
    mesh = None
    if path.suffix.lower() in (".obj", ".glb", ".gltf"):
        model = o3d.io.read_triangle_model(str(path), print_progress=False)
        meshes = list(model.meshes)
        if meshes:
            mesh = _merge_model(model)
    if mesh is None:
        mesh = o3d.io.read_triangle_mesh(str(path), enable_post_processing=False, print_progress=False)
    if len(mesh.triangles) == 0:
        raise InputError("mesh has no triangles (or Open3D cannot read it)", path)
    out = _from_open3d(mesh, name or path.stem)
    vertices = out.vertices * scale
    if not np.isfinite(vertices).all():
        raise InputError("mesh has non-finite vertex coordinates", path)
    if rest_on_base:
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        vertices = vertices - np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    return replace(out, vertices=vertices)


def _merge_model(model):  # noqa: ANN001, ANN202 - open3d TriangleMeshModel -> TriangleMesh
    """One Open3D mesh from a model's parts, with the first textured material's image."""
    import open3d as o3d

    merged = o3d.geometry.TriangleMesh()
    texture = None
    for info in model.meshes:
        part = info.mesh
        material = model.materials[info.material_idx] if info.material_idx < len(model.materials) else None
        if texture is None and material is not None and material.albedo_img is not None \
                and part.has_triangle_uvs():
            texture = material.albedo_img
        merged += part
    if texture is not None and merged.has_triangle_uvs():
        merged.textures = [texture]
        merged.triangle_material_ids = o3d.utility.IntVector(np.zeros(len(merged.triangles), dtype=np.int32))
    return merged
