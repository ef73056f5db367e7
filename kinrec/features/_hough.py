"""The Hough spectrum of an object's contour (Mateo Sanguino & Ponce Gomez, the 2.5D Hough pipeline).

The object's binary mask (from a depth window or the segmentation) gives its contour (``cv2.Canny``);
P points sampled evenly along it vote in the Hough transform HT(theta, rho) of the lines
rho = x cos(theta) + y sin(theta), theta in [0, 180) degrees in steps of ``step`` (the paper's
Delta psi); the Hough spectrum HS(theta) = sum_rho HT(theta, rho)^2, normalised to max 1, scores how
much straight contour runs along each direction. Two spectra are compared by their normalised
circular cross-correlation: its maximum is the fitness w_HS, its arg-max the in-plane rotation.

kinrec's choices where the paper leaves room (all keep the invariances exact for point sets):

- rho is measured from the centroid of the sampled points, so translating the contour leaves HT
  itself unchanged (not only HS);
- the rho bins are ``rho_bins`` per half-extent r_max (the largest distance of a point from that
  centroid), centred on rho = 0 and symmetric (``np.rint``), so scaling the contour scales rho and
  the bins alike (HS keeps its shape) and the bin of -rho mirrors the bin of rho (so the wrap of
  theta at 180 degrees, where the line normal flips, keeps the spectrum circular);
- the correlation is the plain normalised one, sum a b / (|a| |b|) at the best shift, as the
  paper's; every spectrum is positive, so it scores unrelated shapes high (about 0.9), and a zero-mean
  (Pearson) variant spreads them over [-1, 1], but it named fewer mosd/learn objects (0.35 vs 0.49,
  leave one scene out, HS alone, bench_hough2d: it amplifies the noise of nearly flat spectra, e.g. round objects') and
  scores a real view against itself rotated by 30 degrees at only 0.6-0.99.

Angles follow the image: x to the right, y down, theta from +x towards +y. A rotation of the points
by phi in that frame (``p' = R(phi) p``, ``R = [[cos, -sin], [sin, cos]]``, clockwise on screen)
shifts HS circularly by phi / step bins: HS'(theta) = HS(theta - phi). ``cv2.getRotationMatrix2D``
with ``angle=a`` (counter-clockwise on screen) is phi = -a. Since theta only covers half a turn (the
line through theta and theta + 180 is the same), the rotation estimate is defined modulo 180 degrees:
a rotation by phi and by phi + 180 give the same spectrum.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

DEFAULT_STEP = 5.0  # degrees (the paper's Delta psi; 5-10 was its best time/fitness trade-off)
DEFAULT_POINTS = 100  # P (the paper: 50-100 points)
DEFAULT_RHO_BINS = 16  # rho bins per half-extent of the contour (chosen on mosd/learn, bench_hough2d)
ZERO_MEAN = False  # plain normalised correlation (chosen on mosd/learn, bench_hough2d)
STEP_RANGE = (1.0, 10.0)


def clean_mask(mask: np.ndarray, *, close_px: int = 3, min_component: float = 0.1) -> np.ndarray:
    """The object's binary mask cleaned only as much as needed for a contour.

    Args:
        mask: (H, W) bool (or 0/nonzero) object mask, e.g. the pixels of a segmented object.
        close_px: side (pixels) of the square structuring element of a morphological close
            (``cv2.morphologyEx(MORPH_CLOSE)``) that fills the one-pixel depth holes a Kinect mask
            has inside an object; 0 or 1 for none.
        min_component: connected components (8-connected) smaller than this fraction of the
            largest one are dropped (speckle), larger ones are kept: an object split in two by an
            occluder keeps both pieces.

    Returns:
        (H, W) bool.
    """
    import cv2

    m = (np.asarray(mask) != 0).astype(np.uint8)
    if close_px > 1:
        kernel = np.ones((close_px, close_px), np.uint8)
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, kernel)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    if n <= 2:  # background only, or one component
        return m.astype(bool)
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep = np.flatnonzero(areas >= min_component * areas.max()) + 1
    return np.isin(labels, keep)


def mask_contour(mask: np.ndarray, *, clean: bool = True) -> np.ndarray:
    """The object's contour: the Canny edge pixels of its mask, ordered along the edges.

    ``cv2.Canny`` (thresholds 100/200 on the 0/255 mask: every mask border is an edge) marks the
    contour pixels, as the paper does; ``cv2.findContours`` then walks them so that
    ``sample_contour`` can space points by arc length. Each pixel appears once.

    Args:
        mask: (H, W) bool object mask.
        clean: first apply ``clean_mask`` with its defaults.

    Returns:
        (M, 2) int32 (x, y) pixel coordinates; (0, 2) for an empty mask.
    """
    import cv2

    full = np.asarray(mask)
    full = full if full.dtype == bool else full != 0  # a bool mask as it is: no full-frame copy
    rows, cols = np.flatnonzero(full.any(axis=1)), np.flatnonzero(full.any(axis=0))
    if not len(rows):
        return np.zeros((0, 2), np.int32)
    # Work on the object's box (8 ms -> 1 ms on a 640x480 frame), padded so that the close and an
    # object touching the image border still get a closed edge.
    pad = 4
    crop = np.pad(full[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1], pad)
    m = clean_mask(crop) if clean else crop
    edges = cv2.Canny(m.astype(np.uint8) * 255, 100, 200)
    chains, _ = cv2.findContours(edges, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    if not chains:
        return np.zeros((0, 2), np.int32)
    pts = np.concatenate([c.reshape(-1, 2) for c in chains])
    # RETR_LIST walks a one-pixel edge loop from both sides: keep each pixel's first visit.
    _, first = np.unique(pts[:, 1].astype(np.int64) * edges.shape[1] + pts[:, 0], return_index=True)
    return (pts[np.sort(first)] + [cols[0] - pad, rows[0] - pad]).astype(np.int32)


def sample_contour(contour: np.ndarray, n_points: int | Literal["all"] = DEFAULT_POINTS) -> np.ndarray:
    """P points evenly spaced by arc length along an ordered contour (the paper's P).

    Steps longer than 1.5 pixels are jumps between separate edge chains and add no arc length.

    Args:
        contour: (M, 2) ordered contour points (``mask_contour``).
        n_points: P, or "all" for every contour point. When P >= M every point is returned.

    Returns:
        (min(P, M), 2) float64, linearly interpolated between contour points.
    """
    pts = np.asarray(contour, dtype=np.float64).reshape(-1, 2)
    if n_points == "all" or n_points >= len(pts):
        return pts
    if n_points < 1:
        raise ValueError(f"n_points must be >= 1 or 'all', not {n_points!r}")
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    seg[seg > 1.5] = 0.0
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    if arc[-1] == 0:
        return pts[np.linspace(0, len(pts) - 1, n_points).round().astype(int)]
    targets = np.arange(n_points) * (arc[-1] / n_points)
    i = np.clip(np.searchsorted(arc, targets, side="right") - 1, 0, len(pts) - 2)
    span = arc[i + 1] - arc[i]
    t = np.divide(targets - arc[i], span, out=np.zeros_like(targets), where=span > 0)
    return pts[i] + t[:, None] * (pts[i + 1] - pts[i])


def theta_bins(step: float = DEFAULT_STEP) -> np.ndarray:
    """(180 / step,) float64 theta values in degrees, 0, step, ..., 180 - step.

    ``step`` must divide 180 (1, 2, 3, 4, 5, 6, 9, 10 in the paper's range 1-10): otherwise the theta
    grid would not wrap onto itself and a rotation would not be a circular shift.
    """
    if not (STEP_RANGE[0] <= step <= STEP_RANGE[1]) or abs(180.0 / step - round(180.0 / step)) > 1e-9:
        raise ValueError(f"step must divide 180 and lie in {STEP_RANGE[0]:g}-{STEP_RANGE[1]:g} degrees, "
                         f"not {step!r}")
    return np.arange(round(180.0 / step)) * float(step)


def hough_transform(points: np.ndarray, *, step: float = DEFAULT_STEP,
                    rho_bins: int = DEFAULT_RHO_BINS) -> np.ndarray:
    """Hough transform HT(theta, rho) of contour points, all points at once (no loop over points).

    rho = (x - x_c) cos(theta) + (y - y_c) sin(theta), with (x_c, y_c) the points' centroid; bins
    of width r_max / ``rho_bins`` centred on rho = 0 (see the module notes for why).

    Args:
        points: (P, 2) float (x, y) contour points (``sample_contour``).
        step: theta step in degrees (``theta_bins``).
        rho_bins: bins per half-extent r_max.

    Returns:
        (180 / step, 2 * rho_bins + 1) int64 vote counts; row k is theta = k * step, column j is
        rho = (j - rho_bins) * r_max / rho_bins. Each row sums to P. All zero for no points.
    """
    theta = np.deg2rad(theta_bins(step))
    n_rho = 2 * rho_bins + 1
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return np.zeros((len(theta), n_rho), np.int64)
    centred = pts - pts.mean(axis=0)
    r_max = float(np.sqrt((centred ** 2).sum(axis=1).max()))
    normals = np.stack([np.cos(theta), np.sin(theta)])  # (2, K)
    rho = centred @ normals  # (P, K)
    width = r_max / rho_bins if r_max > 0 else 1.0
    # rint is odd-symmetric (half to even): bin(-rho) = -bin(rho) exactly.
    j = np.clip(np.rint(rho / width).astype(np.int64), -rho_bins, rho_bins) + rho_bins
    flat = (np.arange(len(theta)) * n_rho)[None, :] + j
    return np.bincount(flat.ravel(), minlength=len(theta) * n_rho).reshape(len(theta), n_rho)


def hough_spectrum(points: np.ndarray, *, step: float = DEFAULT_STEP,
                   rho_bins: int = DEFAULT_RHO_BINS) -> np.ndarray:
    """Hough spectrum HS(theta) = sum_rho HT(theta, rho)^2, normalised to max 1 (the Hough paper).

    Args:
        points: (P, 2) float (x, y) contour points; step, rho_bins: as ``hough_transform``.

    Returns:
        (180 / step,) float32 in [0, 1] with max 1; all zero for no points.
    """
    ht = hough_transform(points, step=step, rho_bins=rho_bins).astype(np.float64)
    hs = (ht * ht).sum(axis=1)
    top = hs.max()
    return (hs / top if top > 0 else hs).astype(np.float32)


def mask_hough_spectrum(mask: np.ndarray, *, step: float = DEFAULT_STEP,
                        n_points: int | Literal["all"] = DEFAULT_POINTS,
                        rho_bins: int = DEFAULT_RHO_BINS) -> np.ndarray:
    """HS of an object mask: ``mask_contour`` -> ``sample_contour`` -> ``hough_spectrum``.

    mask: (H, W) bool. Returns (180 / step,) float32.
    """
    return hough_spectrum(sample_contour(mask_contour(mask), n_points), step=step, rho_bins=rho_bins)


def spectrum_correlation(scene: np.ndarray, references: np.ndarray, *, zero_mean: bool = ZERO_MEAN) -> np.ndarray:
    """Normalised circular cross-correlation of a scene spectrum with each reference (via FFT).

    c[v, s] = sum_k a[k + s] b_v[k] / (|a| |b_v|), indices mod K, where a and b_v are the spectra
    minus their means when ``zero_mean`` (Pearson correlation at each shift) or as they are. A scene
    spectrum that is reference v shifted by s0 bins (a[k] = b_v[k - s0]) peaks at s = s0 with 1.

    Args:
        scene: (K,) float spectrum. references: (K,) or (V, K) float spectra.
        zero_mean: subtract each spectrum's mean first.

    Returns:
        (V, K) float64 (or (K,) for one reference): in [0, 1] for spectra (non-negative), in
        [-1, 1] when zero-mean; 0 where a spectrum is all zero (or constant, when zero-mean).
    """
    a = np.asarray(scene, dtype=np.float64).ravel()
    b = np.asarray(references, dtype=np.float64)
    single = b.ndim == 1
    b = np.atleast_2d(b)
    if b.shape[1] != len(a):
        raise ValueError(f"spectra of different lengths: {len(a)} and {b.shape[1]}")
    if zero_mean:
        a = a - a.mean()
        b = b - b.mean(axis=1, keepdims=True)
    norm = np.linalg.norm(a) * np.linalg.norm(b, axis=1)
    k = len(a)
    corr = np.fft.irfft(np.fft.rfft(a)[None, :] * np.conj(np.fft.rfft(b, axis=1)), n=k, axis=1)
    corr = np.divide(corr, norm[:, None], out=np.zeros_like(corr), where=norm[:, None] > 0)
    return corr[0] if single else corr


def spectrum_fitness(scene: np.ndarray, references: np.ndarray, *, step: float = DEFAULT_STEP,
                     zero_mean: bool = ZERO_MEAN) -> tuple[np.ndarray, np.ndarray]:
    """Fitness w_HS and in-plane rotation estimate of a scene spectrum against references.

    Args:
        scene: (K,) spectrum; references: (K,) or (V, K); step: their theta step (degrees).
        zero_mean: as ``spectrum_correlation``.

    Returns:
        (w_hs, rotation_deg): each (V,) float64 (scalars' arrays of shape () for one reference).
        w_hs is the correlation's maximum over circular shifts; rotation_deg its arg-max in degrees
        in [0, 180), refined between bins by a parabola through the peak and its two neighbours. It
        is phi of ``p' = R(phi) p`` taking the reference's contour to the scene's, modulo 180
        degrees (see the module notes).
    """
    corr = np.atleast_2d(spectrum_correlation(scene, references, zero_mean=zero_mean))
    k = corr.shape[1]
    rows = np.arange(len(corr))
    peak = corr.argmax(axis=1)
    best = corr[rows, peak]
    left, right = corr[rows, (peak - 1) % k], corr[rows, (peak + 1) % k]
    curv = left - 2 * best + right
    offset = np.divide(left - right, 2 * curv, out=np.zeros_like(best), where=curv < 0)
    rotation = ((peak + np.clip(offset, -0.5, 0.5)) * step) % 180.0
    if np.ndim(references) == 1:
        return best[0], rotation[0]
    return best, rotation


def fused_fitness(w_cs: np.ndarray | float, w_hs: np.ndarray | float, alpha: float = 0.5) -> np.ndarray:
    """The paper's fused fitness w = alpha * w_CS + (1 - alpha) * w_HS, alpha in [0, 1].

    w_cs, w_hs: scalars or arrays of the same shape (colour and Hough fitness). Returns float64.
    """
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"alpha must lie in [0, 1], not {alpha!r}")
    return alpha * np.asarray(w_cs, dtype=np.float64) + (1.0 - alpha) * np.asarray(w_hs, dtype=np.float64)
