"""Parametric household objects built in code, so tests, benches and ``samples/`` need no download.

Each builder returns a ``MeshModel`` in metres, +z up, standing on z = 0, coloured per vertex with
its own "print" (bands, labels, a title block), dense enough for the colour edges to stay sharp at
Kinect resolution. Shapes are surfaces of revolution (``lathe``: can, mug body, bowl, bottle) or
subdivided boxes (box, book); the mug's handle is Open3D's torus. Sizes are those of common
supermarket objects (a 330 ml can is 66 mm x 122 mm).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from kinrec.errors import InputError
from kinrec.render.mesh import MeshModel

ColorFn = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]  # (theta, z, r) -> (N, 3)


def _rgb(hex_color: str) -> np.ndarray:
    h = hex_color.lstrip("#")
    return np.array([int(h[i:i + 2], 16) / 255.0 for i in (0, 2, 4)], dtype=np.float32)


def lathe(profile: list[tuple[float, float]], color: ColorFn, *, segments: int = 96, name: str = "",
          max_step: float = 0.003) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Surface of revolution of a (r, z) profile about the z axis.

    Args:
        profile: polyline of (radius, height) points in metres, e.g. bottom centre -> rim. Segments
            longer than ``max_step`` are subdivided so vertex colours can draw sharp bands.
        color: (theta (N,), z (N,), r (N,)) -> (N, 3) RGB in [0, 1].
        segments: vertices per ring.

    Returns (vertices (V, 3) float64, triangles (T, 3) int32, colours (V, 3) float32).
    """
    pts = [np.asarray(profile[0], dtype=np.float64)]
    for a, b in zip(profile[:-1], profile[1:]):
        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / max_step)))
        pts += [a + (b - a) * k / n for k in range(1, n + 1)]
    prof = np.array(pts)
    theta = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    r = np.repeat(prof[:, 0], segments)
    z = np.repeat(prof[:, 1], segments)
    th = np.tile(theta, len(prof))
    vertices = np.stack([r * np.cos(th), r * np.sin(th), z], axis=1)
    rings = len(prof)
    i = np.arange(rings - 1)[:, None] * segments
    j = np.arange(segments)[None, :]
    a = (i + j).ravel()
    b = (i + (j + 1) % segments).ravel()
    c, d = a + segments, b + segments
    triangles = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]).astype(np.int32)
    colors = np.clip(color(th, z, r), 0, 1).astype(np.float32)
    return vertices, triangles, colors


def grid_box(size: tuple[float, float, float], color: Callable[[int, np.ndarray, np.ndarray], np.ndarray],
             *, step: float = 0.004) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An axis-aligned box [-sx/2, sx/2] x [-sy/2, sy/2] x [0, sz], each face its own grid.

    color: (face index 0-5 = -x, +x, -y, +y, bottom, top; s (N,), t (N,) face coordinates in [0, 1])
    -> (N, 3) RGB. Faces do not share vertices, so a face's colours do not bleed onto its neighbours.
    """
    sx, sy, sz = size
    half = np.array([sx / 2, sy / 2])
    faces = [  # origin, s axis, t axis (each spanning the face)
        (np.array([-half[0], half[1], 0]), np.array([0, -sy, 0]), np.array([0, 0, sz])),
        (np.array([half[0], -half[1], 0]), np.array([0, sy, 0]), np.array([0, 0, sz])),
        (np.array([-half[0], -half[1], 0]), np.array([sx, 0, 0]), np.array([0, 0, sz])),
        (np.array([half[0], half[1], 0]), np.array([-sx, 0, 0]), np.array([0, 0, sz])),
        (np.array([-half[0], half[1], 0]), np.array([sx, 0, 0]), np.array([0, -sy, 0])),
        (np.array([-half[0], -half[1], sz]), np.array([sx, 0, 0]), np.array([0, sy, 0])),
    ]
    verts, tris, cols = [], [], []
    offset = 0
    for k, (origin, s_axis, t_axis) in enumerate(faces):
        ns = max(1, int(np.ceil(np.linalg.norm(s_axis) / step)))
        nt = max(1, int(np.ceil(np.linalg.norm(t_axis) / step)))
        s, t = np.meshgrid(np.linspace(0, 1, ns + 1), np.linspace(0, 1, nt + 1))
        s, t = s.ravel(), t.ravel()
        verts.append(origin + s[:, None] * s_axis + t[:, None] * t_axis)
        cols.append(np.clip(color(k, s, t), 0, 1))
        i = np.arange(nt)[:, None] * (ns + 1)
        j = np.arange(ns)[None, :]
        a = (i + j).ravel()
        b, c = a + 1, a + ns + 1
        d = c + 1
        tris.append(np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]) + offset)
        offset += len(s)
    return (np.concatenate(verts), np.concatenate(tris).astype(np.int32),
            np.concatenate(cols).astype(np.float32))


def _box_symmetries(height: float, square: bool = False) -> np.ndarray:
    """Rotations by 180 degrees about the box's three axes through its centre (plus identity)."""
    c = np.array([0.0, 0.0, height / 2])
    out = [np.eye(4)]
    for axis in range(3):
        r = -np.eye(3)
        r[axis, axis] = 1.0
        t = np.eye(4)
        t[:3, :3] = r
        t[:3, 3] = c - r @ c
        out.append(t)
    if square:
        for angle in (np.pi / 2, 3 * np.pi / 2):
            out.append(_rot_z(angle))
    return np.array(out)


def _rot_z(angle: float) -> np.ndarray:
    t = np.eye(4)
    c, s = np.cos(angle), np.sin(angle)
    t[:2, :2] = [[c, -s], [s, c]]
    return t


def _z_symmetries(step_deg: float = 5.0) -> np.ndarray:
    """A continuous symmetry about z, sampled every ``step_deg`` (BOP samples it the same way)."""
    return np.array([_rot_z(np.deg2rad(a)) for a in np.arange(0, 360, step_deg)])


def _band(values: np.ndarray, edges: list[float], colors: list[np.ndarray]) -> np.ndarray:
    """colors[i] where edges[i-1] <= value < edges[i] (len(colors) = len(edges) + 1)."""
    idx = np.searchsorted(np.asarray(edges), values, side="right")
    return np.asarray(colors)[idx]


# --------------------------------------------------------------------------------------------- builders

def box(name: str = "box") -> MeshModel:
    """A 90 x 60 x 200 mm cereal box: red with a yellow band and a white panel on the wide faces."""
    red, yellow, white, blue = _rgb("c8202a"), _rgb("f2c318"), _rgb("f4f4f0"), _rgb("1f4aa8")

    def color(face: int, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        out = _band(t, [0.62, 0.74], [red, yellow, red])
        if face in (2, 3):  # wide faces: a white panel with a blue logo square
            panel = (s > 0.2) & (s < 0.8) & (t > 0.15) & (t < 0.5)
            out[panel] = white
            logo = (s > 0.38) & (s < 0.62) & (t > 0.24) & (t < 0.41)
            out[logo] = blue
        if face in (4, 5):
            out[:] = yellow if face == 5 else red
        return out

    v, t, c = grid_box((0.09, 0.06, 0.20), color)
    return MeshModel(name, v, t, c, category="box", color="red", symmetries=_box_symmetries(0.20))


def book(name: str = "book") -> MeshModel:
    """A 150 x 210 x 30 mm book lying flat: orange cover with a dark title block, white page edges."""
    orange, navy, white, cream = _rgb("e8731c"), _rgb("1b2a4a"), _rgb("f6f3ea"), _rgb("e9dfc4")

    def color(face: int, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        if face == 5:  # the cover
            out = np.tile(orange, (len(s), 1))
            out[(t > 0.55) & (t < 0.8) & (s > 0.1) & (s < 0.9)] = navy
            out[(t > 0.15) & (t < 0.22) & (s > 0.25) & (s < 0.75)] = navy
            return out
        if face == 0:  # the spine
            out = np.tile(orange, (len(s), 1))
            out[(s > 0.3) & (s < 0.7)] = navy
            return out
        if face == 4:
            return np.tile(orange, (len(s), 1))
        return _band(t, [0.12, 0.88], [orange, cream, orange]) if face in (1, 2, 3) else np.tile(white, (len(s), 1))

    v, t, c = grid_box((0.15, 0.21, 0.03), color)
    return MeshModel(name, v, t, c, category="book", color="orange", symmetries=_box_symmetries(0.03))


def can(name: str = "can") -> MeshModel:
    """A 330 ml drinks can (66 x 122 mm): red label with a white wave, aluminium top and bottom."""
    red, white, metal = _rgb("d01c1f"), _rgb("f5f5f5"), _rgb("b8bcc2")
    profile = [(0.0, 0.0), (0.026, 0.0), (0.033, 0.008), (0.033, 0.112), (0.027, 0.122), (0.0, 0.122)]

    def color(theta: np.ndarray, z: np.ndarray, r: np.ndarray) -> np.ndarray:
        out = np.where(((z > 0.009) & (z < 0.111))[:, None], red, metal)
        wave = np.abs(z - (0.06 + 0.018 * np.sin(2 * theta))) < 0.006
        out[wave & (z > 0.009) & (z < 0.111)] = white
        return out

    v, t, c = lathe(profile, color, name=name)
    return MeshModel(name, v, t, c, category="can", color="red", symmetries=_z_symmetries())


def bottle(name: str = "bottle") -> MeshModel:
    """A 250 mm bottle: green body with a white label band, a red cap."""
    green, white, red = _rgb("2e8b4a"), _rgb("f0f0ea"), _rgb("c0272d")
    profile = [(0.0, 0.0), (0.032, 0.0), (0.036, 0.006), (0.036, 0.155), (0.026, 0.19), (0.014, 0.212),
               (0.014, 0.232), (0.016, 0.232), (0.016, 0.25), (0.0, 0.25)]

    def color(theta: np.ndarray, z: np.ndarray, r: np.ndarray) -> np.ndarray:
        out = _band(z, [0.06, 0.12, 0.231], [green, white, green, red])
        return out

    v, t, c = lathe(profile, color, name=name)
    return MeshModel(name, v, t, c, category="bottle", color="green", symmetries=_z_symmetries())


def bowl(name: str = "bowl") -> MeshModel:
    """A 170 mm bowl, 65 mm high, with a foot ring: pale blue outside, white inside, navy rim."""
    blue, white, navy = _rgb("7fb2e5"), _rgb("f7f7f2"), _rgb("20336b")
    rim_out, rim_in = 0.085, 0.079
    outer = [(0.0, 0.0), (0.035, 0.0), (0.035, 0.006), (0.05, 0.012)]
    outer += [(0.05 + (rim_out - 0.05) * np.sin(a), 0.012 + 0.053 * (1 - np.cos(a)))
              for a in np.linspace(0.1, np.pi / 2, 12)]
    inner = [(rim_in * np.sin(a), 0.065 - 0.057 * np.cos(a) * 1.0) for a in np.linspace(np.pi / 2, 0.0, 16)]
    profile = outer + [(rim_in, 0.065)] + inner + [(0.0, 0.008)]

    def color(theta: np.ndarray, z: np.ndarray, r: np.ndarray) -> np.ndarray:
        # inside = below the outer wall at this height; the outer wall is at r >= the inner one
        out = np.where((z > 0.061)[:, None], navy, blue)
        inside = r < 0.05 + (rim_out - 0.05) * np.clip((z - 0.012) / 0.053, 0, 1) - 0.004
        out[inside & (z <= 0.061)] = white
        return out

    v, t, c = lathe(profile, color, name=name)
    return MeshModel(name, v, t, c, category="bowl", color="blue", symmetries=_z_symmetries())


def mug(name: str = "mug") -> MeshModel:
    """An 82 x 95 mm mug with a handle: dark blue outside with a yellow stripe, white inside."""
    import open3d as o3d

    blue, yellow, white = _rgb("1d3f8f"), _rgb("f2c318"), _rgb("f2f2ee")
    r_out, r_in, h = 0.041, 0.037, 0.095
    profile = [(0.0, 0.0), (r_out - 0.003, 0.0), (r_out, 0.003), (r_out, h), (r_in, h), (r_in, 0.008),
               (0.0, 0.008)]

    def color(theta: np.ndarray, z: np.ndarray, r: np.ndarray) -> np.ndarray:
        out = np.where((r < r_in + 1e-6)[:, None] & (z > 0.0079)[:, None], white, blue)
        stripe = (np.abs(z - 0.07) < 0.006) & (r > r_in + 1e-6)
        out[stripe] = yellow
        return out

    v, t, c = lathe(profile, color, name=name)
    handle = o3d.geometry.TriangleMesh.create_torus(torus_radius=0.024, tube_radius=0.0065,
                                                    radial_resolution=40, tubular_resolution=16)
    hv = np.asarray(handle.vertices)
    hv = np.stack([hv[:, 0], hv[:, 2], hv[:, 1]], axis=1)  # ring in the x-z plane
    keep_x = hv[:, 0] > -0.005  # only the outer half shows; the rest is inside the wall
    hv = hv + np.array([r_out + 0.006, 0.0, 0.05])
    ht = np.asarray(handle.triangles)
    ht = ht[keep_x[ht].all(axis=1)]
    hc = np.tile(blue, (len(hv), 1)).astype(np.float32)
    vertices = np.concatenate([v, hv])
    triangles = np.concatenate([t, ht + len(v)]).astype(np.int32)
    return MeshModel(name, vertices, triangles, np.concatenate([c, hc]), category="mug", color="blue")


PARAMETRIC_MODELS: dict[str, Callable[..., MeshModel]] = {
    "box": box, "can": can, "mug": mug, "bowl": bowl, "bottle": bottle, "book": book,
}


def parametric_model(name: str) -> MeshModel:
    """The built-in model called ``name`` (``box``, ``can``, ``mug``, ``bowl``, ``bottle``, ``book``).

    Raises ``InputError`` listing the names for any other.
    """
    if name not in PARAMETRIC_MODELS:
        raise InputError(f"no built-in model {name!r}; choose one of {', '.join(PARAMETRIC_MODELS)} "
                         "or give a mesh file")
    return PARAMETRIC_MODELS[name](name)


def model_or_mesh(spec: str, *, scale: float = 1.0) -> MeshModel:
    """A built-in model by name, or a mesh file (``load_mesh``, resting on its base) by path."""
    from pathlib import Path

    from kinrec.render.mesh import load_mesh

    if spec in PARAMETRIC_MODELS:
        return parametric_model(spec)
    path = Path(spec)
    if not path.exists() and path.suffix == "":
        return parametric_model(spec)  # says which names exist
    return load_mesh(path, scale=scale, rest_on_base=True)


def wood_texture(size: int = 256, seed: int = 7) -> np.ndarray:
    """(size, size, 3) uint8 light wood grain: a seeded procedural table-top print."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:size, 0:size] / size
    warp = 0.04 * np.sin(2 * np.pi * (3 * y + rng.random())) + 0.02 * np.sin(2 * np.pi * (7 * y + rng.random()))
    rings = 0.5 + 0.5 * np.sin(2 * np.pi * 14 * (x + warp))
    fibre = rng.normal(0, 0.04, (size, size)).cumsum(axis=0) * 0.05
    t = np.clip(0.55 * rings + 0.45 * (0.5 + fibre), 0, 1)[..., None]
    light, dark = np.array([214, 178, 132], dtype=np.float64), np.array([168, 124, 82], dtype=np.float64)
    return np.clip(light * (1 - t) + dark * t, 0, 255).astype(np.uint8)


def table_plane(size: tuple[float, float] = (1.6, 1.2), *, tile: float = 0.4,
                texture: np.ndarray | None = None, name: str = "table") -> MeshModel:
    """A textured table top: the rectangle ``size`` (m) centred at the origin in the plane z = 0,
    its wood texture repeating every ``tile`` metres."""
    sx, sy = size[0] / 2, size[1] / 2
    vertices = np.array([[-sx, -sy, 0], [sx, -sy, 0], [sx, sy, 0], [-sx, sy, 0]], dtype=np.float64)
    triangles = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32)
    uv = vertices[:, :2] / tile
    return MeshModel(name, vertices, triangles, triangle_uvs=uv[triangles],
                     texture=wood_texture() if texture is None else texture, category="table")


def turntable(radius: float = 0.3, color: str = "8c8f94", name: str = "turntable") -> MeshModel:
    """A flat grey disc of ``radius`` (m) in the plane z = 0: the support the training views stand on,
    large enough for table-top segmentation to find it, with no depth beyond (a far background)."""
    rgb = _rgb(color)
    v, t, c = lathe([(0.0, 0.0), (radius, 0.0)], lambda th, z, r: np.tile(rgb, (len(th), 1)),
                    segments=96, max_step=radius)
    return MeshModel(name, v, t, c, category="table")
