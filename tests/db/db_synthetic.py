"""Small synthetic training views (random arrays): the database tests need no descriptor code.

A plain module (not conftest.py) so tests can import ``make_view``; the fixtures are re-exported
by tests/db/conftest.py.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from kinrec.db import DESCRIPTOR_SIZES, ViewRecord


def make_view(rng: np.random.Generator, name: str = "coke_can_1", category: str = "soda_can",
              color: str = "cola", n_cloud: int | None = None, normals: bool = True, pose: bool = True,
              descriptors: dict[str, int] | None = None, index: int = 0) -> ViewRecord:
    """A view with random descriptors, cloud, normals, geometry and metainfo."""
    m = int(rng.integers(1, 60)) if n_cloud is None else n_cloud
    cloud = rng.normal(size=(m, 3)).astype(np.float32)
    sizes = DESCRIPTOR_SIZES if descriptors is None else descriptors
    pose_matrix = None
    if pose:
        pose_matrix = np.eye(4)
        pose_matrix[:3, 3] = rng.normal(size=3)
    return ViewRecord(
        name=name, category=category, color=color,
        descriptors={k: rng.random(d, dtype=np.float32) for k, d in sizes.items()},
        cloud=cloud,
        cloud_normals=rng.normal(size=(m, 3)).astype(np.float32) if normals else None,
        centroid=rng.normal(size=3), size=rng.random(3), n_points=int(rng.integers(m, 20 * m + 1)),
        pose=pose_matrix, source=f"/data/{name}/{name}_{index}.pcd",
        time=f"2026-12-12T07:{index % 60:02d}:00+00:00",
        meta={"turntable_deg": str(10 * index), "note": "ünïcode ok"},
    )


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261212)


@pytest.fixture
def views(rng: np.random.Generator) -> Callable[..., list[ViewRecord]]:
    """views(name, n, **kw) -> n random views of one object."""
    def build(name: str = "coke_can_1", n: int = 3, **kw) -> list[ViewRecord]:
        return [make_view(rng, name=name, index=i, **kw) for i in range(n)]
    return build
