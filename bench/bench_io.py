"""Reading sensor files: kinrec.io.read_pcd on the mOSD scenes and PCL's VFH views, vs PCL's loadPCDFile.

Each file is read once to warm the OS cache, then timed 5 times; the figure is the best of 5 per
file, then the median and 90th percentile over files. PCL's ``ms_load`` (pcl::io::loadPCDFile, one
cold run per scene in a fresh process) comes from ``../shared/reference/mosd_segment/``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import DATA, REFERENCE, median_p90, need_shared, write_section  # noqa: E402

from kinrec.io.pcd import read_pcd  # noqa: E402


def _best_ms(path: Path, repeats: int = 5) -> float:
    read_pcd(path)
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        read_pcd(path)
        best = min(best, time.perf_counter() - t)
    return best * 1000


def main() -> None:
    need_shared()
    scenes = sorted((DATA / "mosd" / "learn").glob("learn*.pcd"))
    views = sorted((DATA / "vfh_views").glob("*/*_nxyz.pcd"))[::4]
    rows = []
    for label, files, note in [
        ("mOSD learn scenes (640x480 organised, binary_compressed)", scenes, "label x y z rgba"),
        ("VFH views (unorganised ASCII, ~3-8k points)", views, "13 fields incl. normals, u v"),
    ]:
        ms = [_best_ms(p) for p in files]
        med, p90 = median_p90(ms)
        rows.append((label, len(files), med, p90, note))
        print(f"{label}: {len(files)} files, median {med:.1f} ms, p90 {p90:.1f} ms")
    learn0 = _best_ms(DATA / "mosd" / "learn" / "learn0.pcd")
    print(f"learn0.pcd: {learn0:.1f} ms")
    references = sorted((REFERENCE / "mosd_segment").glob("learn*.json"))
    pcl = [json.loads(p.read_text())["ms_load"] for p in references]
    pcl_med, pcl_p90 = median_p90(pcl) if pcl else (float("nan"), float("nan"))

    lines = ["## Reading sensor files (`kinrec.io.read_pcd`)", "",
             "| files | n | median ms | p90 ms | fields |", "|---|---|---|---|---|"]
    lines += [f"| {label} | {n} | {med:.1f} | {p90:.1f} | {note} |" for label, n, med, p90, note in rows]
    lines += ["", f"`learn0.pcd`: {learn0:.1f} ms. PCL 1.13 `pcl::io::loadPCDFile` on the same 45 scenes "
              f"(reference `ms_load`, cold, fresh process): median {pcl_med:.1f} ms, p90 {pcl_p90:.1f} ms."]
    write_section("io", "\n".join(lines))


if __name__ == "__main__":
    main()
