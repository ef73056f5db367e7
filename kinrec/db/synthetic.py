"""Synthetic model databases of up to ~10^6 views, made by perturbing real descriptors (for scale
benchmarks and tests of the approximate index; never for recognition).

A real training set has a few hundred objects with a few hundred views each (the Washington RGB-D
Object Dataset: ~250,000 views of 300 objects). The generator turns the real views of a few objects
(e.g. the 134 PCL views of ``vfh_views``) into that many by three perturbations, each modelled on
where real histograms vary:

1. **Object**: each synthetic object is a real one seen through a smooth multiplicative field over
   the bins (log-normal, ``object_spread``, smoothed over ``object_smoothing`` neighbouring bins)
   — a different shape of the same kind, keeping the real bin structure (empty bins stay empty).
2. **Viewpoint**: a view interpolates two consecutive real views of its base object (the real
   views are taken around a turntable, so views in between lie between them).
3. **Sampling**: the histogram is re-drawn as counts of a finite cloud: each block is a sample of
   about ``n_points`` pairs/points (uniform in ``points_range``), normalised to sum 100 as
   ``pcl::VFHEstimation`` does; this gives real histograms' noise and their empty bins.

Nearest-neighbour structure then looks like a real database's: views of one object form a curve
with noisy neighbours, objects of one base form a family, and the families are far apart.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kinrec.db.views import ViewRecord

# Blocks normalised to 100 each: VFH (paper binning) f1, f2, f3, f4 (distance; all zero without
# distance normalisation), viewpoint; FPFH+hue: the three FPFH blocks and the hue block.
VFH_BLOCKS: tuple[tuple[int, int], ...] = ((0, 45), (45, 90), (90, 135), (135, 180), (180, 308))
FPFH_HUE_BLOCKS: tuple[tuple[int, int], ...] = ((0, 45), (45, 90), (90, 135), (135, 255))
HUE_BINS = 120
_BLOCK = 1024  # views made together from one random stream


@dataclass(frozen=True)
class SyntheticConfig:
    """How far synthetic views stray from the real ones they are made of."""

    object_spread: float = 0.35
    """Log-sd of the per-object bin field: 0.35 makes sibling objects of one base about as far apart
    (chi-square ~ 20-60) as the real different objects of ``vfh_views`` are at their closest."""
    object_smoothing: float = 2.0
    """Gaussian sd (bins) of that field: real shape differences move neighbouring bins together."""
    points_range: tuple[int, int] = (800, 5000)
    """Points (pairs) per view drawn for the sampling noise: the 5 mm-to-full-resolution sizes of
    real table-top views at ~1 m (``vfh_views``: 1,000-6,000 points)."""
    hue_peaks: tuple[int, int] = (1, 3)
    """Colour peaks per synthetic object's hue block (a label and a body colour, say)."""


def _smooth_field(rng: np.random.Generator, width: int, spread: float, smoothing: float) -> np.ndarray:
    """(width,) positive multiplicative field, log-normal with Gaussian-correlated neighbours."""
    white = rng.standard_normal(width + 8 * int(np.ceil(smoothing)))
    x = np.arange(-4 * np.ceil(smoothing), 4 * np.ceil(smoothing) + 1)
    kernel = np.exp(-0.5 * (x / max(smoothing, 1e-9)) ** 2)
    kernel /= np.sqrt((kernel ** 2).sum())  # unit variance after smoothing
    field = np.convolve(white, kernel, mode="valid")[:width]
    return np.exp(spread * field)


def _resample(p: np.ndarray, n_points: np.ndarray, blocks: Sequence[tuple[int, int]],
              rng: np.random.Generator) -> np.ndarray:
    """Counts of ``n_points`` draws per block of the (V, D) weights ``p``, each block to 100.

    Poisson counts normalised by their own total: the multinomial given that total, ten times
    faster than ``Generator.multinomial`` row by row.
    """
    out = np.zeros(p.shape, np.float32)
    for lo, hi in blocks:
        w = p[:, lo:hi]
        total = w.sum(axis=1, keepdims=True)
        live = total[:, 0] > 0
        if not live.any():
            continue
        counts = rng.poisson(n_points[live, None] * (w[live] / total[live])).astype(np.float64)
        drawn = counts.sum(axis=1, keepdims=True)
        empty = drawn[:, 0] == 0  # (vanishingly rare) no draw at all: keep the expected histogram
        counts[empty] = w[live][empty]
        drawn[empty] = total[live][empty]
        out[np.flatnonzero(live), lo:hi] = (100.0 * counts / drawn).astype(np.float32)
    return out


def hue_blocks(n_objects: int, rng: np.random.Generator, config: SyntheticConfig = SyntheticConfig()
               ) -> np.ndarray:
    """(n_objects, 120) float64 expected hue histograms: 1-3 von Mises peaks per object, sum 100."""
    theta = (np.arange(HUE_BINS) + 0.5) * 2 * np.pi / HUE_BINS
    out = np.zeros((n_objects, HUE_BINS))
    for j in range(n_objects):
        for _ in range(int(rng.integers(config.hue_peaks[0], config.hue_peaks[1] + 1))):
            centre, kappa = rng.uniform(0, 2 * np.pi), rng.uniform(5, 60)
            out[j] += rng.uniform(0.2, 1.0) * np.exp(kappa * (np.cos(theta - centre) - 1))
    return 100.0 * out / out.sum(axis=1, keepdims=True)


class SyntheticViews:
    """Histograms of synthetic views made from real ones (see the module docstring).

    Args:
        seeds: one (m_i, 308) float array per real object, its views in turntable order (m_i >= 1),
            VFH with the paper's binning (blocks ``VFH_BLOCKS``).
        n_objects: synthetic objects; object j is made from seed ``j % len(seeds)``.
        seed: random seed; the same seed gives the same objects and views.
    """

    def __init__(self, seeds: Sequence[np.ndarray], n_objects: int, seed: int = 0,
                 config: SyntheticConfig = SyntheticConfig()) -> None:
        if not seeds or any(np.ndim(s) != 2 or len(s) == 0 for s in seeds):
            raise ValueError("seeds: one non-empty (m, D) array per real object")
        self.seeds = [np.asarray(s, np.float64) for s in seeds]
        self.width = self.seeds[0].shape[1]
        self.n_objects = n_objects
        self.config = config
        rng = np.random.default_rng(seed)
        self.base = np.arange(n_objects) % len(self.seeds)
        self.fields = np.stack([_smooth_field(rng, self.width, config.object_spread, config.object_smoothing)
                                for _ in range(n_objects)])
        self.hue = hue_blocks(n_objects, rng, config)
        self._seed = seed

    def objects_of(self, start: int, stop: int) -> np.ndarray:
        """(stop - start,) int64 object of views start..stop-1 (views cycle through the objects)."""
        return np.arange(start, stop, dtype=np.int64) % self.n_objects

    def batch(self, start: int, stop: int) -> dict[str, np.ndarray]:
        """Descriptors of views start..stop-1: ``vfh`` (V, 308) and ``fpfh_hue`` (V, 255) float32.

        A view's histograms depend only on its index and the generator's seed (views are made in
        fixed blocks of ``_BLOCK``), so a database grown batch by batch equals one made at once.
        """
        first, last = start // _BLOCK, (stop - 1) // _BLOCK if stop > start else start // _BLOCK - 1
        parts = [self._block(b) for b in range(first, last + 1)]
        if not parts:
            return {"vfh": np.zeros((0, 308), np.float32), "fpfh_hue": np.zeros((0, 255), np.float32)}
        lo = start - first * _BLOCK
        return {k: np.concatenate([p[k] for p in parts])[lo:lo + stop - start] for k in parts[0]}

    def _block(self, b: int) -> dict[str, np.ndarray]:
        start = b * _BLOCK
        n = _BLOCK
        objects = self.objects_of(start, start + n)
        rng = np.random.default_rng([self._seed, b])
        p = np.empty((n, self.width))
        t = rng.random(n)
        for base in np.unique(self.base[objects]):
            rows = np.flatnonzero(self.base[objects] == base)
            s = self.seeds[base]
            i = rng.integers(0, len(s), len(rows))
            j = (i + 1) % len(s)  # the turntable closes: the last view neighbours the first
            p[rows] = (1 - t[rows, None]) * s[i] + t[rows, None] * s[j]
        p *= self.fields[objects]
        lo, hi = self.config.points_range
        n_points = rng.integers(lo, hi + 1, n)
        vfh = _resample(p, n_points, VFH_BLOCKS, rng)
        colour = self.hue[objects] * np.exp(0.15 * rng.standard_normal((n, HUE_BINS)))
        shape_colour = np.concatenate([p[:, :135], colour], axis=1)
        fpfh_hue = _resample(shape_colour, n_points, FPFH_HUE_BLOCKS, rng)
        return {"vfh": vfh, "fpfh_hue": fpfh_hue}

    def records(self, start: int, stop: int, cloud_points: int = 600) -> list[ViewRecord]:
        """Whole database rows for views start..stop-1: the histograms above plus every other
        descriptor the database stores (random, right sizes), a cloud of ``cloud_points`` points with
        normals, geometry and metainfo — sized like real rows, for storage benchmarks."""
        from kinrec.db.views import DESCRIPTOR_SIZES

        descs = self.batch(start, stop)
        rng = np.random.default_rng([self._seed, start, stop, 1])
        objects = self.objects_of(start, stop)
        out = []
        for k in range(stop - start):
            j = int(objects[k])
            d = {key: rng.random(size, dtype=np.float32) for key, size in DESCRIPTOR_SIZES.items()}
            d["vfh"], d["fpfh_hue"] = descs["vfh"][k], descs["fpfh_hue"][k]
            out.append(ViewRecord(
                name=f"object_{j:04d}", category=f"kind_{int(self.base[j]):02d}", color="",
                descriptors=d,
                cloud=rng.random((cloud_points, 3), dtype=np.float32),
                cloud_normals=rng.random((cloud_points, 3), dtype=np.float32),
                centroid=rng.random(3), size=rng.random(3), n_points=5000, pose=np.eye(4),
                source=f"synthetic/object_{j:04d}/view_{start + k:07d}.pcd",
                meta={"synthetic": "1"},
            ))
        return out

    def iter_batches(self, n_views: int, batch: int = 10_000) -> Iterator[dict[str, np.ndarray]]:
        """Descriptors of views 0..n_views-1 in batches of ``batch`` (bounded memory)."""
        for start in range(0, n_views, batch):
            yield self.batch(start, min(n_views, start + batch))


def seeds_from_views(matrix: np.ndarray, names: np.ndarray) -> list[np.ndarray]:
    """Seeds for ``SyntheticViews`` from real descriptors: the (V, D) rows grouped by object name
    (in the order objects first appear, each object's rows in stored order)."""
    names = np.asarray(names)
    order = list(dict.fromkeys(names.tolist()))
    return [np.asarray(matrix)[names == n] for n in order]


def load_reference_seeds(folder: str | Path) -> list[np.ndarray]:
    """The paper-binned VFHs of PCL's reference output ``vfh_views/<object>.jsonl`` (computed with the
    files' normals; see ``../shared/reference/README.md``): one (m, 308) array per object, views in
    file-name order."""
    seeds = []
    for path in sorted(Path(folder).glob("*.jsonl")):
        rows = [json.loads(line)["file_normals"]["vfh_paper"] for line in path.read_text().splitlines() if line]
        if rows:
            seeds.append(np.asarray(rows, np.float64))
    if not seeds:
        raise ValueError(f"no reference VFHs (*.jsonl) in {folder}")
    return seeds
