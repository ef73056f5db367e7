"""Model database speed: write, append one view, load, query and remove on a 1,000-view HDF5 file.

Synthetic views sized like the real ones: every descriptor of ``DESCRIPTOR_SIZES`` and a 5 mm voxel
cloud of 600 points with normals (a turntable view of a can or a carton at ~1 m).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import median_p90, write_section  # noqa: E402

from kinrec.db import DESCRIPTOR_SIZES, ModelDB, ViewRecord  # noqa: E402

N_OBJECTS, VIEWS_PER_OBJECT, CLOUD_POINTS, REPEATS = 28, 36, 600, 5


def _views(rng: np.random.Generator, name: str, n: int) -> list[ViewRecord]:
    return [ViewRecord(
        name=name, category="soda_can", color="cola",
        descriptors={k: rng.random(d, dtype=np.float32) for k, d in DESCRIPTOR_SIZES.items()},
        cloud=rng.random((CLOUD_POINTS, 3), dtype=np.float32),
        cloud_normals=rng.random((CLOUD_POINTS, 3), dtype=np.float32),
        centroid=rng.random(3), size=rng.random(3), n_points=5000, pose=np.eye(4),
        source=f"/data/{name}/{name}_{i:03d}.pcd", meta={"turntable_deg": str(10 * i)},
    ) for i in range(n)]


def _timed(fn, repeats: int = REPEATS) -> tuple[float, float]:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return median_p90(times)


def main() -> None:
    rng = np.random.default_rng(0)
    records = [v for j in range(N_OBJECTS) for v in _views(rng, f"object_{j:02d}", VIEWS_PER_OBJECT)]
    extra = _views(rng, "extra", 1)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.h5"

        def write_all() -> None:
            ModelDB.create(path, overwrite=True).append(records)

        rows.append((f"create + append {len(records)} views (one batch)", *_timed(write_all)))
        db = ModelDB(path)
        size = path.stat().st_size
        rows.append(("load() all views", *_timed(db.load)))
        rows.append(("ModelDB(path) (open + header checks)", *_timed(lambda: ModelDB(path))))
        rows.append(("views_of(one object, 36 views)", *_timed(lambda: db.views_of("object_07"))))
        rows.append(("list_objects()", *_timed(db.list_objects)))

        def append_remove() -> None:
            db.append(extra)
            db.remove("extra")

        label = f"append 1 view to {len(records)} + remove it (2 atomic writes)"
        rows.append((label, *_timed(append_remove)))
        views = db.load()
    lines = [
        "## Model database (HDF5)",
        "",
        f"{len(records)} synthetic views ({N_OBJECTS} objects x {VIEWS_PER_OBJECT}), descriptors "
        + ", ".join(f"{k} ({d})" for k, d in DESCRIPTOR_SIZES.items())
        + f", {CLOUD_POINTS}-point clouds with normals; file {size / 2**20:.1f} MiB, "
        f"{views.cloud_points.shape[0]} cloud points. Median and p90 of {REPEATS} runs.",
        "",
        "| operation | median (ms) | p90 (ms) |",
        "|---|---:|---:|",
    ]
    lines += [f"| {name} | {1e3 * med:.1f} | {1e3 * p90:.1f} |" for name, med, p90 in rows]
    markdown = "\n".join(lines)
    print(markdown)
    write_section("db", markdown)


if __name__ == "__main__":
    main()
