"""A small deterministic database with every descriptor a calibration reads (imported by the
calibration tests; ``test_calibration_sampling`` keeps its ``/stats`` as computed before sampling)."""

from __future__ import annotations

import numpy as np

from kinrec.db.views import ModelViews

WIDTHS = {"vfh": 308, "vfh_pcl": 308, "crh": 90, "fpfh_hue": 255, "hs_hist": 960, "hough_spectrum": 36,
          "color_spectrum": 48}
"""Descriptor key -> bins (Hough spectrum at the default 5 degree step)."""


def small_database(n_objects: int = 7, views: int = 6, seed: int = 3) -> ModelViews:
    """``n_objects`` objects of ``views`` views, each view a noisy copy of its object's prototype per
    descriptor; view j of every object cut from scene j; the last object has a single view (an
    unknown for leave-one-view-out)."""
    rng = np.random.default_rng(seed)
    protos = {k: rng.random((n_objects, w)) ** 3 + 0.01 for k, w in WIDTHS.items()}
    names, sources, sizes = [], [], []
    rows: dict[str, list[np.ndarray]] = {k: [] for k in WIDTHS}
    for o in range(n_objects):
        for j in range(1 if o == n_objects - 1 else views):
            names.append(f"obj{o}")
            sources.append(f"scene{j}.pcd#[{o}]")
            sizes.append([0.05 + 0.01 * o, 0.05, 0.1 + 0.02 * o])
            for k, p in protos.items():
                rows[k].append(p[o] * np.exp(0.3 * rng.standard_normal(len(p[o]))))
    descriptors = {k: np.array(r, np.float32) for k, r in rows.items()}
    for k in ("vfh", "fpfh_hue"):
        descriptors[k] *= 100 / descriptors[k].sum(axis=1, keepdims=True)
    descriptors["hs_hist"] /= descriptors["hs_hist"].sum(axis=1, keepdims=True)
    v = len(names)
    descriptors["hough_contour"] = rng.random((v, 400)).astype(np.float32)
    return ModelViews(names=np.array(names), categories=np.array(names), colors=np.full(v, ""),
                      sources=np.array(sources), descriptors=descriptors, centroids=np.zeros((v, 3)),
                      sizes=np.array(sizes, float), n_points=np.zeros(v, np.int64),
                      cloud_points=np.zeros((0, 3), np.float32), cloud_offsets=np.zeros(v + 1, np.int64),
                      cloud_normals=None, poses=np.full((v, 4, 4), np.nan))
