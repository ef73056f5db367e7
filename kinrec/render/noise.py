"""The Kinect v1 sensor model applied to an exact rendering (``--noise kinect``).

Formulas and sources (also in ``docs/render.md``):

- **Disparity quantisation** (Khoshelham & Elberink, Sensors 2012; Smisek et al., ICCV-W 2011): the
  Kinect measures disparity d = f b / z in 1/8-pixel steps (f ~ 580 px for the IR camera, baseline
  b ~ 7.5 cm), so z is reported as f b / (round(8 f b / z) / 8) and the step is
  dz = z^2 / (8 f b) ~ 2.9e-3 z^2 m (0.7 mm at 0.5 m, 2.9 mm at 1 m, 6.5 mm at 1.5 m).
- **Axial noise** (Nguyen, Izadi & Lovell, 3DIMPVT 2012, eq. 4): Gaussian with
  sigma_z(z, theta) = 0.0012 + 0.0019 (z - 0.4)^2 + 0.0001 / sqrt(z) * theta^2 / (pi/2 - theta)^2 m
  (z in m, theta the incidence angle; the last term is theirs for theta > 60 degrees, kept for all).
- **Lateral noise** (Nguyen et al. 2012, eq. 3): the depth edge wanders by a Gaussian offset with
  sigma_L = 0.8 + 0.035 theta / (pi/2 - theta) pixels: each pixel within 3 px of a depth step takes
  the depth of the pixel at its offset (nearest), which frays object outlines the way the Kinect's
  do (elsewhere such a shift is far below the axial noise, so it is not drawn).
- **Missing depth**: surfaces beyond ``max_incidence_deg`` from the ray (no speckle comes back;
  Nguyen et al. report unusable depth past ~70-80 degrees) have none, partly from
  ``grazing_start_deg`` (linear ramp of the drop probability); pixels at a depth discontinuity of
  more than ``edge_jump`` drop with ``edge_drop`` probability (the correlation window straddles two
  depths), the far side of the edge only; and the Kinect's 0.5 m near limit (``min_depth``).
- **Colour**: a Gaussian blur of ``color_blur_sigma`` px (the Bayer demosaic and JPEG-like softness
  of the Kinect's RGB camera) and Gaussian sensor noise of ``color_noise`` grey levels (OpenCV's
  generator, seeded from the caller's).

All randomness comes from one ``numpy.random.Generator`` seeded by the caller (the colour noise's
OpenCV generator is seeded from it): a seed gives the same noisy frame on every run, in any thread.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class KinectNoise:
    """Parameters of the Kinect v1 sensor model (defaults: the papers' values for a Kinect v1)."""

    focal_ir: float = 580.0
    """IR camera focal length (px) in the disparity equation (Khoshelham & Elberink 2012: ~580)."""
    baseline: float = 0.075
    """IR projector-camera baseline (m): 7.5 cm in every Kinect v1 calibration."""
    disparity_step: float = 1.0 / 8.0
    """Disparity resolution (px): the Kinect interpolates disparity to 1/8 pixel."""
    axial: bool = True
    """Add Nguyen et al.'s axial Gaussian noise before quantising."""
    lateral: bool = True
    """Resample depth at Nguyen et al.'s lateral Gaussian pixel offsets."""
    max_incidence_deg: float = 80.0
    """No depth past this incidence angle (Nguyen et al.: unusable past ~70-80 degrees)."""
    grazing_start_deg: float = 70.0
    """The drop probability ramps linearly from 0 here to 1 at ``max_incidence_deg``."""
    edge_jump: float = 0.02
    """A depth step (m) to a neighbour larger than this marks an object edge."""
    edge_drop: float = 0.5
    """Probability that the far-side pixel of an object edge has no depth (Kinect's edge holes)."""
    min_depth: float = 0.5
    """The Kinect v1 returns nothing nearer than ~0.5 m (its specification's near limit)."""
    max_depth: float = 4.0
    """... nor farther than ~4 m in default mode."""
    color_blur_sigma: float = 0.7
    """Gaussian blur (px) of the RGB image: the Kinect's colour camera is soft at VGA."""
    color_noise: float = 2.0
    """Standard deviation (grey levels) of the colour sensor's noise."""

    @property
    def quantisation_step_coefficient(self) -> float:
        """c in dz = c z^2 (1/m): disparity_step / (f b); ~2.9e-3 for the Kinect v1."""
        return self.disparity_step / (self.focal_ir * self.baseline)


def quantise_depth(depth: np.ndarray, noise: KinectNoise | None = None) -> np.ndarray:
    """Depth as the Kinect reports it from 1/8-pixel disparity steps.

    depth: (H, W) float metres, 0 = no reading. Returns (H, W) float32, 0 kept:
    z_q = f b / (round(d / s) s) with d = f b / z and s the disparity step.
    """
    p = noise or KinectNoise()
    z = np.asarray(depth, dtype=np.float32)
    fb = np.float32(p.focal_ir * p.baseline)
    out = np.zeros_like(z)
    valid = z > 0
    disparity = np.round(fb / z[valid] / np.float32(p.disparity_step)) * np.float32(p.disparity_step)
    out[valid] = np.where(disparity > 0, fb / np.maximum(disparity, np.float32(1e-12)), 0.0)
    return out


def axial_sigma(z: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Nguyen et al. (2012) eq. 4: axial noise sigma (m) at depth z (m), incidence theta (rad)."""
    theta = np.minimum(theta, np.deg2rad(89.0))
    grazing = 0.0001 / np.sqrt(np.maximum(z, 1e-6)) * theta**2 / (np.pi / 2 - theta) ** 2
    return 0.0012 + 0.0019 * (z - 0.4) ** 2 + grazing


def lateral_sigma_px(theta: np.ndarray) -> np.ndarray:
    """Nguyen et al. (2012) eq. 3: lateral noise sigma (pixels) at incidence theta (rad)."""
    theta = np.minimum(theta, np.deg2rad(89.0))
    return 0.8 + 0.035 * theta / (np.pi / 2 - theta)


def _edge_far_side(depth: np.ndarray, jump: float) -> np.ndarray:
    """(H, W) bool: valid pixels with a 4-neighbour nearer by more than ``jump`` (or no reading).

    Neighbours wrap around the image border (as ``np.roll`` would); each difference of adjacent
    pixels is computed once and read from both sides (z_i - z_j = -(z_j - z_i) exactly in IEEE).
    When the readings keep off the border, only their bounding window plus a one-pixel ring of no
    reading is computed: a pixel's neighbours are the same there, so the result is too.
    """
    rows, cols = np.flatnonzero((depth > 0).any(axis=1)), np.flatnonzero((depth > 0).any(axis=0))
    h, w = depth.shape
    if not len(rows):
        return np.zeros(depth.shape, dtype=bool)
    if rows[0] > 0 and cols[0] > 0 and rows[-1] < h - 1 and cols[-1] < w - 1:
        v0, v1, u0, u1 = rows[0] - 1, rows[-1] + 2, cols[0] - 1, cols[-1] + 2
        edge = np.zeros(depth.shape, dtype=bool)
        edge[v0:v1, u0:u1] = _edge_far_side_full(depth[v0:v1, u0:u1], jump)
        return edge
    return _edge_far_side_full(depth, jump)


def _edge_far_side_full(depth: np.ndarray, jump: float) -> np.ndarray:
    z = np.where(depth > 0, depth, np.inf)
    edge = np.zeros(depth.shape, dtype=bool)
    with np.errstate(invalid="ignore"):  # inf - inf where neither pixel has a reading
        d = z[1:] - z[:-1]  # d[i] = z[i + 1] - z[i]
        edge[1:] |= d > jump
        edge[:-1] |= -d > jump
        edge[0] |= (z[0] - z[-1]) > jump
        edge[-1] |= (z[-1] - z[0]) > jump
        d = z[:, 1:] - z[:, :-1]
        edge[:, 1:] |= d > jump
        edge[:, :-1] |= -d > jump
        edge[:, 0] |= (z[:, 0] - z[:, -1]) > jump
        edge[:, -1] |= (z[:, -1] - z[:, 0]) > jump
    edge &= depth > 0
    return edge


def apply_kinect_noise(depth: np.ndarray, rgb: np.ndarray, cos_incidence: np.ndarray,
                       rng: np.random.Generator, noise: KinectNoise | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """The Kinect v1 model (module doc) applied to an exact rendering.

    Args:
        depth: (H, W) float32 metres, 0 = nothing hit.
        rgb: (H, W, 3) uint8.
        cos_incidence: (H, W) |cos| of the incidence angle per pixel.
        rng: the random generator (seeded by the caller).

    Returns (depth (H, W) float32 metres with 0 = no reading, rgb (H, W, 3) uint8).
    """
    p = noise or KinectNoise()
    z0 = np.asarray(depth, dtype=np.float32)
    h, w = z0.shape
    # Incidence angles: arccos only where a surface was hit (elsewhere cos is 0: theta = pi/2).
    hit0 = np.flatnonzero(z0.ravel() > 0)
    theta0 = np.full((h, w), np.arccos(np.float32(0.0)), dtype=np.float32)
    theta0.ravel()[hit0] = np.arccos(np.clip(np.asarray(cos_incidence, dtype=np.float32).ravel()[hit0], 0.0, 1.0))
    z, theta = z0.copy(), theta0.copy()
    edges = _edge_far_side(z0, p.edge_jump)
    if p.lateral:
        # Only where a pixel's neighbourhood holds a depth step does the offset change anything
        # visible; on smooth surfaces a (mostly sub-pixel) shift is far below the axial noise.
        near = np.flatnonzero(cv2.dilate(edges.astype(np.uint8), np.ones((7, 7), np.uint8)))
        sigma = lateral_sigma_px(theta0.ravel()[near])
        off = np.rint(rng.standard_normal((2, len(near)), dtype=np.float32) * sigma).astype(np.int64)
        src_v = np.clip(near // w + off[1], 0, h - 1)
        src_u = np.clip(near % w + off[0], 0, w - 1)
        z.ravel()[near] = z0[src_v, src_u]
        theta.ravel()[near] = theta0[src_v, src_u]
    flat_z, flat_t = z.ravel(), theta.ravel()
    valid = np.flatnonzero(flat_z > 0)
    keep = np.ones(len(valid), dtype=bool)
    lo, hi = np.deg2rad(p.grazing_start_deg), np.deg2rad(p.max_incidence_deg)
    t_valid = flat_t[valid]
    graze = np.flatnonzero(t_valid > lo)
    p_graze = np.clip((t_valid[graze] - lo) / max(hi - lo, 1e-9), 0.0, 1.0)
    keep[graze[rng.random(len(graze)) < p_graze]] = False
    edge_valid = np.flatnonzero(_edge_far_side(z, p.edge_jump).ravel()[valid])
    keep[edge_valid[rng.random(len(edge_valid)) < p.edge_drop]] = False
    zv = flat_z[valid]
    if p.axial:
        zv = zv + rng.standard_normal(len(zv), dtype=np.float32) * axial_sigma(zv, t_valid).astype(np.float32)
    zv = quantise_depth(np.where(keep, zv, 0.0), p)
    zv[(zv < p.min_depth) | (zv > p.max_depth)] = 0.0
    out = np.zeros(h * w, dtype=np.float32)
    out[valid] = zv

    img = rgb.astype(np.float32)
    if p.color_blur_sigma > 0:
        img = cv2.GaussianBlur(img, (0, 0), p.color_blur_sigma)
    if p.color_noise > 0:
        # OpenCV's Gaussian generator (Marsaglia's ziggurat on its thread-local multiply-with-carry
        # RNG) draws these 921,600 numbers 3x faster than numpy's; seeded from ``rng`` after every
        # depth draw, so the frame is still one function of the caller's seed (in any thread).
        sensor = np.empty(img.shape, dtype=np.float32)
        cv2.setRNGSeed(int(rng.integers(1, 2**31)))
        cv2.randn(sensor.reshape(h, -1), 0.0, float(p.color_noise))  # one channel: sigma for all three
        img += sensor
    img += np.float32(0.5)  # round when truncating to uint8
    np.clip(img, 0, 255, out=img)
    return out.reshape(h, w), img.astype(np.uint8)
