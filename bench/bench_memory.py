"""Peak memory of ``describe``, ``segment``, ``train`` and ``recognize`` on 1 M and 5 M point clouds.

The clouds are generated (no data set has frames this large): an organised frame of a table 1 m
away seen from above at 45 degrees with three boxes on it, back-projected through the Kinect v1
intrinsics scaled to 1280 x 800 (1.02 M points) and 2880 x 1800 (5.18 M points), 1 mm depth noise,
written as binary PCD. Each command runs in its own process (``kinrec`` as a user runs it), its peak
resident memory read from ``getrusage(RUSAGE_CHILDREN)``; an address-space limit of
``LIMIT_GIB`` keeps a runaway command from taking the shared machine down (it then fails with an
"out of memory" line, reported here as over the limit). The budget is 2 GiB per command (issue 14).

``describe`` gets the whole frame as one view (what a careless user gives it); ``train`` a dataset
of one object whose only view is the whole frame (reduced to the object nearest the camera);
``recognize`` the frame against a database trained from ``samples/train``.
"""

from __future__ import annotations

import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, write_section  # noqa: E402

from kinrec.frame import Frame, Intrinsics  # noqa: E402
from kinrec.io.pcd import write_pcd  # noqa: E402

SIZES = {"1 M": (1280, 800), "5 M": (2880, 1800)}
BUDGET_GIB = 2.0
LIMIT_GIB = 4.0   # address-space cap of each measured process (a safety net, above the budget)
KINREC = [sys.executable, "-c", "from kinrec.cli.main import run; run()"]


def table_scene(width: int, height: int, seed: int = 0) -> Frame:
    """An organised (height, width) frame: a table plane 1 m away, tilted 45 degrees, three boxes on it."""
    rng = np.random.default_rng(seed)
    intr = Intrinsics().scaled(width, height)
    u = (np.arange(width) - intr.cx) / intr.fx
    v = (np.arange(height) - intr.cy) / intr.fy
    ray = np.stack(np.broadcast_arrays(u[None, :], v[:, None], np.ones((height, width))), axis=-1)
    # Table plane through (0, 0, 1) with normal (0, -1, -1)/sqrt2 (facing the camera, y down).
    normal = np.array([0.0, -1.0, -1.0]) / np.sqrt(2)
    point = np.array([0.0, 0.0, 1.0])
    t_table = (point @ normal) / (ray @ normal)
    depth = t_table.copy()
    # Boxes: raise the surface towards the camera by a box height inside each footprint (a 2.5D model).
    for (bx, by), size, h in (((-0.15, 0.0), 0.08, 0.12), ((0.0, 0.05), 0.06, 0.20), ((0.15, -0.02), 0.1, 0.08)):
        hit = t_table[..., None] * ray
        inside = (np.abs(hit[..., 0] - bx) < size / 2) & (np.abs(hit[..., 1] - by) < size / 2)
        depth[inside] = (point + h * normal) @ normal / (ray[inside] @ normal)
    depth = depth + rng.normal(scale=0.001, size=depth.shape)
    depth[(depth < 0.3) | (depth > 3.0)] = np.nan
    points = (ray * depth[..., None]).reshape(-1, 3).astype(np.float32)
    colors = rng.integers(0, 256, size=(len(points), 3), dtype=np.uint8)
    return Frame(points=points, colors=colors, shape=(height, width), intrinsics=intr)


def peak_rss(argv: list[str], timeout: float = 1800) -> tuple[float, int, float, str]:
    """(peak resident GiB, exit code, seconds, last stderr line) of ``kinrec argv`` in a fresh process."""
    limit = int(LIMIT_GIB * 2**30)

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    probe = ("import resource, subprocess, sys; p = subprocess.run(sys.argv[1:], preexec_fn=None); "
             "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, p.returncode)")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", probe, *KINREC, *argv], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=cap)
    seconds = time.perf_counter() - t0
    kib, rc = proc.stdout.split()[-2:]
    last = (proc.stderr.strip().splitlines() or [""])[-1]
    return int(kib) / 2**20, int(rc), seconds, last


def main() -> None:
    rows = []
    with tempfile.TemporaryDirectory(prefix="kinrec-memory-") as tmp:
        tmp = Path(tmp)
        db = tmp / "samples.h5"
        subprocess.run([*KINREC, "train", str(ROOT / "samples" / "train"), "--db", str(db), "--jobs", "1"],
                       check=True, capture_output=True)
        for label, (w, h) in SIZES.items():
            scene = tmp / f"scene_{w}x{h}.pcd"
            frame = table_scene(w, h)
            write_pcd(scene, frame)
            n_finite = int(np.isfinite(frame.points[:, 2]).sum())
            del frame
            dataset = tmp / f"dataset_{w}x{h}" / "scene_object"
            dataset.mkdir(parents=True)
            (dataset / "view.pcd").symlink_to(scene)
            commands = {
                "describe": ["describe", str(scene), "--json"],
                "segment": ["segment", str(scene), "--json"],
                "train": ["train", str(dataset.parent), "--db", str(tmp / f"t{w}.h5"), "--jobs", "1", "--json"],
                "recognize": ["recognize", str(scene), "--db", str(db), "--json"],
            }
            for name, argv in commands.items():
                gib, rc, seconds, last = peak_rss(argv)
                # exit 1 is "nothing recognised" (the boxes are not in the samples database), not a failure
                done = rc == 0 or (name == "recognize" and rc == 1)
                ok = "yes" if gib <= BUDGET_GIB and done else "**no**"
                rows.append(f"| {name} | {label} ({w}x{h}, {n_finite / 1e6:.2f} M finite) | {gib:.2f} | {rc} | "
                            f"{seconds:.0f} | {ok} | {last[:90]} |")
                print(rows[-1], flush=True)
    table = "\n".join(["| command | cloud | peak RSS (GiB) | exit | s | within 2 GiB | last stderr line |",
                       "|---|---|---|---|---|---|---|", *rows])
    write_section("memory", f"""## Peak memory on 1 M and 5 M point clouds

Generated organised table scenes (bench/bench_memory.py: a tilted table 1 m away with three boxes, Kinect v1
intrinsics scaled up, 1 mm depth noise), each command in a fresh process, peak resident set from
`getrusage`, address space capped at {LIMIT_GIB:g} GiB. Budget: {BUDGET_GIB:g} GiB per command. No parameter
was chosen on this data: the caps are the commands' defaults.

{table}
""")


if __name__ == "__main__":
    main()
