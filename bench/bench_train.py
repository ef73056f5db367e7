"""Training speed on the real vfh_views views: what describing one view costs, descriptor by
descriptor, and ``kinrec train``'s throughput for the work of 2026-12-15 (``--methods vfh,fpfh-hue``)
beside every registered method (``kinrec train`` without ``--methods``, with the fused combiner fit).

CPU time (``time.process_time``; worker processes by ``getrusage(RUSAGE_CHILDREN)``) is the figure
to compare on a shared machine; wall time and the load average are given beside it. About 40 s.
"""

from __future__ import annotations

import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import DATA, need_shared, write_section  # noqa: E402

from kinrec.io import load_frame  # noqa: E402
from kinrec.recognize import describe_points, descriptor_keys  # noqa: E402
from kinrec.recognize.image_object import image_object  # noqa: E402
from kinrec.recognize.registry import method_descriptors  # noqa: E402
from kinrec.recognize.training import train_database  # noqa: E402

TWO = ("vfh", "fpfh-hue")
"""The methods whose descriptors training computed on 2026-12-15 (84 views/s then, Intel VM)."""


def view_files() -> list[Path]:
    """Every view of the 8 vfh_views objects (the descriptor files beside them are not views)."""
    return sorted(p for p in (DATA / "vfh_views").glob("*/*_nxyz.pcd"))


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def per_descriptor(files: list[Path]) -> dict[str, list[float]]:
    """CPU ms per view of each stage of describing a training view, in this process: loading,
    each registered descriptor (``describe_points(timings=...)``), the rest of ``describe_points``
    (voxel grid, normals, the 5 mm model cloud, its kd-tree, the size), and - already inside the
    first image descriptor's figure - the view's image form that ``hough_spectrum``, ``sift`` and
    ``orb`` share."""
    out: dict[str, list[float]] = {}
    for path in files:
        c0 = time.process_time()
        frame = load_frame(path).dropna()
        c1 = time.process_time()
        timings: dict[str, float] = {}
        describe_points(frame.points, frame.colors, frame=frame, timings=timings)
        c2 = time.process_time()
        image_object(frame)
        c3 = time.process_time()
        out.setdefault("load", []).append((c1 - c0) * 1e3)
        for key, seconds in timings.items():
            out.setdefault(key, []).append(seconds * 1e3)
        out.setdefault("rest", []).append((c2 - c1 - sum(timings.values())) * 1e3)
        out.setdefault("total", []).append((c2 - c0) * 1e3)
        out.setdefault("image", []).append((c3 - c2) * 1e3)
    return out


def train_run(methods: tuple[str, ...] | None, db: Path, jobs: int = 2) -> dict[str, float]:
    """``kinrec train vfh_views --methods ...`` (2 processes): views/s of describing (what the command
    prints), CPU ms per view over all processes, and the calibrate-and-write time after it."""
    c0, k0, w0 = time.process_time(), _cpu_children(), time.perf_counter()
    done = train_database(DATA / "vfh_views", db, n_jobs=jobs, methods=methods, overwrite=True)
    wall = time.perf_counter() - w0
    cpu = time.process_time() - c0 + _cpu_children() - k0
    return {"views": done.views_added, "views_per_s": done.views_added / done.describe_seconds,
            "describe_s": done.describe_seconds, "calibrate_s": wall - done.describe_seconds,
            "cpu_ms_per_view": cpu / done.views_added * 1e3, "wall_s": wall,
            "combiner": float("fused_combiner" in done.stats)}


def main() -> None:
    need_shared()
    files = view_files()
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    per_descriptor(files[:4])  # warm-up: imports and first-call costs
    stages = per_descriptor(files[::2])
    with tempfile.TemporaryDirectory() as tmp:
        runs = {"two": train_run(TWO, Path(tmp) / "two.h5"), "all": train_run(None, Path(tmp) / "all.h5")}
    seconds = time.perf_counter() - t0
    load1 = os.getloadavg()[0]
    two_keys = set(method_descriptors(TWO))
    mean = {k: float(np.mean(v)) for k, v in stages.items()}
    for k, v in mean.items():
        print(f"{k:16s} {v:7.2f} ms CPU / view")
    for k, r in runs.items():
        print(k, {a: round(b, 2) for a, b in r.items()})
    rows = [f"| {k} | {mean[k]:.2f} | {'yes' if k in two_keys else ''} |" for k in descriptor_keys()]
    n = len(stages["total"])
    two_ms = mean["load"] + mean["rest"] + sum(mean[k] for k in two_keys)
    lines = [
        "## Training speed — vfh_views (8 real objects, 134 views)",
        "",
        f"Describing one training view, CPU ms per view in one process (mean over the {n} even views; "
        "`describe_points(timings=...)`), every registered descriptor. The view's image form (mask, "
        f"grey image: {mean['image']:.2f} ms) is made once and counted in the first descriptor that "
        "needs it (`hough_spectrum`); `sift` and `orb` reuse it.",
        "",
        "| stage | CPU ms / view | in `--methods vfh,fpfh-hue` |",
        "|---|---:|---|",
        f"| load (ASCII PCD) | {mean['load']:.2f} | yes |",
        *rows,
        f"| rest: voxel grid, normals, 5 mm model cloud, kd-tree, size | {mean['rest']:.2f} | yes |",
        f"| **total** | **{mean['total']:.2f}** | {two_ms:.2f} |",
        "",
        f"`kinrec train vfh_views` (2 processes, {runs['all']['views']} views, `train_database`): describing "
        "(the views/s the command prints), CPU over all processes, then calibration and the HDF5 write.",
        "",
        "| training for | views/s (wall) | CPU ms / view (all processes) | calibrate + write (s, wall) | "
        "fused combiner fit |",
        "|---|---:|---:|---:|---|",
    ]
    for key, label in (("two", "`--methods vfh,fpfh-hue` (the 2026-12-15 work: 84 views/s on the Intel VM)"),
                       ("all", "every method (the default)")):
        r = runs[key]
        lines.append(f"| {label} | {r['views_per_s']:.1f} | {r['cpu_ms_per_view']:.1f} | {r['calibrate_s']:.2f} | "
                     f"{'yes' if r['combiner'] else 'no'} |")
    lines += ["", f"Load average {load0:.1f} when the run began and {load1:.1f} at its end, on {os.cpu_count()} "
              f"cores (wall figures are upper bounds when it exceeds the cores); `python bench/bench_train.py` "
              f"took {seconds:.0f} s."]
    write_section("train", "\n".join(lines))


if __name__ == "__main__":
    main()
