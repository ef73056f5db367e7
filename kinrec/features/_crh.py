"""Camera Roll Histogram (Aldoma et al., "CAD-model recognition and 6DOF pose estimation using 3D
cues", ICCV Workshops 2011) as ``pcl::CRHEstimation`` in PCL 1.13, and the roll alignment of two views
by phase correlation (``pcl::CRHAlignment``).

VFH is invariant to the camera roll (rotation about the line of sight to the object); the CRH recovers
it: the view is rotated so that its centroid lies on the +z axis, then each normal votes, with its
length in the xy plane as weight, for the 4-degree bin of its angle about z. A roll of the view by phi
shifts that histogram circularly by phi, i.e. multiplies its spectrum by exp(-i k phi), which phase
correlation measures.
"""

from __future__ import annotations

import numpy as np

from kinrec.features._pair import as_xyz
from kinrec.features._vfh import centroid_f32

N_BINS = 90
BIN_DEG = 360 // N_BINS  # 4
PADDED_BINS = 180  # PCL's zero padding: 2-degree roll resolution


def _axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """(3, 3) float64 rotation by ``angle`` (rad) about unit ``axis`` (Rodrigues)."""
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return c * np.eye(3) + s * k + (1 - c) * np.outer(axis, axis)


def camera_axis_rotation(centroid: np.ndarray) -> np.ndarray:
    """(3, 3) float64 rotation that brings the direction of ``centroid`` (camera at the origin) onto
    +z, as ``pcl::CRHEstimation``: angle -asin(|c_hat x z|) about c_hat x z, with c_hat = -c/|c|.

    (For the centroid in front of the camera (z > 0) this is the shortest rotation onto +z.)
    """
    c = np.asarray(centroid, dtype=np.float64).reshape(3)
    c_hat = -c / np.linalg.norm(c)
    axis = np.cross(c_hat, [0.0, 0.0, 1.0])
    sin = np.linalg.norm(axis)
    if sin == 0:
        return np.eye(3)
    return _axis_angle_matrix(axis / sin, -np.arcsin(min(sin, 1.0)))


def crh(points: np.ndarray, normals: np.ndarray, *, centroid: np.ndarray | None = None) -> np.ndarray:
    """CRH of one view, as ``pcl::CRHEstimation<PointXYZ, Normal, Histogram<90>>`` (camera at origin).

    Parameters
    ----------
    points
        (N, 3) float32 points of the view (only used for the centroid).
    normals
        (N, 3) float32 finite normals.
    centroid
        (3,) view centroid; default ``compute3DCentroid`` of the points.

    Returns
    -------
    (90,) float32: the real FFT of the 90-bin weighted roll histogram, divided by Re F0:
        [0] = 1, then Re F_k, Im F_k for k = 1..44, and [89] = Re F_45. A view without any
        normal across the line of sight (PCL would divide by zero) gives [1, 0, ..., 0].
    """
    pts = as_xyz(points)
    nrm = as_xyz(normals, "normals", np.float64)
    if len(pts) != len(nrm):
        raise ValueError(f"{len(pts)} points but {len(nrm)} normals")
    out = np.zeros(N_BINS, dtype=np.float64)
    out[0] = 1.0
    if len(pts) == 0:
        return out.astype(np.float32)
    c = centroid_f32(pts) if centroid is None else np.asarray(centroid, dtype=np.float64)
    rot = camera_axis_rotation(c)
    nr = nrm @ rot.T
    nx, ny = nr[:, 0], nr[:, 1]
    # PCL: int(((atan2(ny, nx) + pi) * 180 / pi) / 4) % 90 (truncation; angles are >= 0 here)
    bins = (((np.arctan2(ny, nx) + np.pi) * 180.0 / np.pi) / BIN_DEG).astype(np.int64) % N_BINS
    w = np.sqrt(nx * nx + ny * ny)
    if not w.sum() > 1e-9 * len(w):  # round-off only: no roll information
        return out.astype(np.float32)
    hist = np.bincount(bins, weights=w, minlength=N_BINS) / w.sum()
    spec = np.fft.rfft(hist)
    spec = spec / spec[0].real
    out[0] = spec[0].real
    out[1:N_BINS - 1:2] = spec[1:N_BINS // 2].real
    out[2:N_BINS - 1:2] = spec[1:N_BINS // 2].imag
    out[N_BINS - 1] = spec[N_BINS // 2].real
    return out.astype(np.float32)


def _spectrum(crh_values: np.ndarray) -> np.ndarray:
    """(46,) complex spectrum back from a (90,) CRH."""
    h = np.asarray(crh_values, dtype=np.float64).reshape(N_BINS)
    spec = np.zeros(N_BINS // 2 + 1, dtype=np.complex128)
    spec[0] = h[0]
    spec[1:N_BINS // 2] = h[1:N_BINS - 1:2] + 1j * h[2:N_BINS - 1:2]
    spec[N_BINS // 2] = h[N_BINS - 1]
    return spec


def roll_correlation(crh_scene: np.ndarray, crh_model: np.ndarray) -> np.ndarray:
    """(180,) float64 phase correlation of two CRHs over roll angles 0, 2, ..., 358 degrees.

    Value i is the normalised cross-power spectrum ``S * conj(M) / |S * conj(M)|`` inverse-transformed
    after zero-padding to 180 bins; it peaks at i = phi / 2 deg when the scene view is the model view
    rolled by phi (rotated by +phi about the line of sight, right-handed, camera looking along +z).
    """
    cross = _spectrum(crh_scene) * np.conj(_spectrum(crh_model))
    mag = np.abs(cross)
    cross = np.divide(cross, mag, out=np.zeros_like(cross), where=mag > 0)
    padded = np.zeros(PADDED_BINS // 2 + 1, dtype=np.complex128)
    padded[:len(cross)] = cross
    # Scaled so that identical CRHs give 1 at roll 0 (91 unit terms: DC and 45 conjugate pairs).
    return np.fft.irfft(padded, n=PADDED_BINS) * PADDED_BINS / (N_BINS + 1)


def crh_roll_candidates(crh_scene: np.ndarray, crh_model: np.ndarray, *, threshold: float = 0.8,
                        min_separation_bins: int = 5, max_candidates: int = 5
                        ) -> list[tuple[float, float]]:
    """Roll angles that align a model view with a scene view (``pcl::CRHAlignment``'s peak rule).

    The phase correlation (``roll_correlation``) is scanned from its highest value down; a roll is
    kept if its value is at least ``threshold`` times the maximum and it lies at least
    ``min_separation_bins`` (2-degree bins, circularly) from every roll already kept.

    Parameters
    ----------
    crh_scene, crh_model
        (90,) CRHs (``crh``) of the scene object and of a model view.

    Returns
    -------
    Up to ``max_candidates`` ``(roll_rad, peak_value)``, best first; roll in [0, 2 pi). Rotating
        the model view by roll about its line of sight matches the scene (see ``roll_transform``).
    """
    corr = roll_correlation(crh_scene, crh_model)
    order = np.argsort(-corr, kind="stable")
    best = corr[order[0]]
    kept: list[int] = []
    for i in order:
        if corr[i] < threshold * best or len(kept) >= max_candidates:
            break
        if all(min(abs(int(i) - j), PADDED_BINS - abs(int(i) - j)) >= min_separation_bins for j in kept):
            kept.append(int(i))
    step = 2 * np.pi / PADDED_BINS
    return [(i * step, float(corr[i])) for i in kept]


def roll_transform(model_centroid: np.ndarray, scene_centroid: np.ndarray, roll: float) -> np.ndarray:
    """(4, 4) float64 rigid transform taking a model view onto a scene view for one CRH roll.

    The model view is rotated so that its centroid is on the camera's +z axis (the CRH frame), its
    centroid moved to the origin, rolled by ``roll`` about z, then taken to the scene's CRH frame
    backwards and onto the scene centroid:
    ``T = Tr(c_s) R_s^T Rz(roll) R_m Tr(-c_m)``, with ``R = camera_axis_rotation(c)``.
    Apply as ``p_scene = T[:3, :3] @ p_model + T[:3, 3]``.
    """
    cm = np.asarray(model_centroid, dtype=np.float64).reshape(3)
    cs = np.asarray(scene_centroid, dtype=np.float64).reshape(3)
    rz = _axis_angle_matrix(np.array([0.0, 0.0, 1.0]), float(roll))
    rot = camera_axis_rotation(cs).T @ rz @ camera_axis_rotation(cm)
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = cs - rot @ cm
    return t
