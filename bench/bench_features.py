"""Descriptors (kinrec.features) on PCL's 134 VFH views: time per view and exactness against PCL 1.13.

Per view, each step is timed as the best of 3 runs (FPFH: one run): normals at 0.015 m
(``estimate_normals``), VFH (both binnings), CRH, FPFH+hue (hue histogram + VFH bins) and per-point FPFH
at 0.03 m. Exactness is measured against ``../shared/reference/vfh_views`` with the same normals (the
file's, and PCL's estimated ones from ``vfh_views_normals``). PCL's own per-view figures come from
``anchor_views_8.json`` (one thread, the same data). ``--quick``: FPFH on every 4th view only.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import DATA, REFERENCE, median_p90, need_shared, write_section  # noqa: E402

from kinrec.features import (  # noqa: E402
    chi_square_many,
    crh,
    estimate_normals,
    fpfh,
    fpfh_hue,
    organized_normals,
    vfh,
)
from kinrec.io.pcd import read_pcd  # noqa: E402

KEYS = ("file_normals", "estimated_normals")


def _best_ms(fn, repeats: int = 3) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best * 1000, out


def _views() -> list[dict]:
    views = []
    for jsonl in sorted((REFERENCE / "vfh_views").glob("*.jsonl")):
        for line in jsonl.read_text().splitlines():
            rec = json.loads(line)
            frame = read_pcd(DATA / "vfh_views" / jsonl.stem / rec["file"], drop_nan=True)
            est = read_pcd(REFERENCE / rec["estimated_normals"]["normals_file"]).normals.astype(np.float32)
            normals = {"file_normals": frame.normals.astype(np.float32), "estimated_normals": est}
            views.append({"name": f"{jsonl.stem}/{rec['file']}", "rec": rec, "points": frame.points,
                          "colors": frame.colors, "normals": normals})
    return views


def _samples() -> dict:
    """VFH and CRH exactness on PCL's sample clouds (``pcl_samples.jsonl``)."""
    off, crh_err, n_sets = 0, 0.0, 0
    for line in (REFERENCE / "pcl_samples.jsonl").read_text().splitlines():
        rec = json.loads(line)
        frame = read_pcd(DATA / "pcl_samples" / rec["file"], drop_nan=True)
        est = read_pcd(REFERENCE / rec["estimated_normals"]["normals_file"]).normals.astype(np.float32)
        for key, normals in (("file_normals", frame.normals), ("estimated_normals", est)):
            if rec[key] is None or normals is None:
                continue
            ok = np.isfinite(normals).all(axis=1)
            p, n = frame.points[ok], np.asarray(normals, np.float32)[ok]
            for binning, field in (("pcl", "vfh"), ("paper", "vfh_paper")):
                diff = np.abs(vfh(p, n, binning=binning) - np.asarray(rec[key][field], np.float32))
                off += int(np.count_nonzero(diff > 1e-3))
            crh_err = max(crh_err, float(np.abs(crh(p, n) - np.asarray(rec[key]["crh"])).max()))
            n_sets += 1
    return {"off": off, "crh": crh_err, "n": n_sets}


def _angles_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a, b = a.astype(np.float64), b.astype(np.float64)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b)))


def main() -> None:
    need_shared()
    quick = "--quick" in sys.argv
    load_before = os.getloadavg()[0]
    views = _views()
    print(f"{len(views)} views, {sum(len(v['points']) for v in views) / len(views):.0f} points on average")
    ms: dict[str, list[float]] = {k: [] for k in ("normals", "vfh", "vfh_pcl", "crh", "fpfh_hue", "fpfh")}
    vfh_off = {(k, b): 0 for k in KEYS for b in ("pcl", "paper")}
    vfh_exact = {(k, b): 0 for k in KEYS for b in ("pcl", "paper")}
    vfh_max = {(k, b): 0.0 for k in KEYS for b in ("pcl", "paper")}
    crh_max = dict.fromkeys(KEYS, 0.0)
    fpfh_max = dict.fromkeys(KEYS, 0.0)
    within2, nan_agree, worst_view = [], 0, 1.0
    n_fpfh = 0
    for idx, view in enumerate(views):
        pts = view["points"]
        t, normals = _best_ms(lambda pts=pts: estimate_normals(pts, radius=0.015))
        ms["normals"].append(t)
        ref_n = view["normals"]["estimated_normals"]
        nan_ref = ~np.isfinite(ref_n).all(axis=1)
        nan_agree += int(np.array_equal(nan_ref, ~np.isfinite(normals).all(axis=1)))
        ang = _angles_deg(normals[~nan_ref], ref_n[~nan_ref])
        within2.append(ang <= 2.0)
        worst_view = min(worst_view, float(np.mean(ang <= 2.0)))
        for key in KEYS:
            n_all = view["normals"][key]
            ok = np.isfinite(n_all).all(axis=1)
            p, n = pts[ok], n_all[ok]
            res = view["rec"][key]
            for binning, field in (("pcl", "vfh"), ("paper", "vfh_paper")):
                t, h = _best_ms(lambda p=p, n=n, b=binning: vfh(p, n, binning=b))
                if key == "file_normals":
                    ms["vfh" if binning == "paper" else "vfh_pcl"].append(t)
                diff = np.abs(h - np.asarray(res[field], dtype=np.float32))
                vfh_off[key, binning] += int(np.count_nonzero(diff > 1e-3))
                vfh_exact[key, binning] += int(np.count_nonzero(diff == 0))
                vfh_max[key, binning] = max(vfh_max[key, binning], float(diff.max()))
            t, c = _best_ms(lambda p=p, n=n: crh(p, n))
            if key == "file_normals":
                ms["crh"].append(t)
                h = vfh(p, n)
                t, _ = _best_ms(lambda h=h, colors=view["colors"][ok]: fpfh_hue(h, colors))
                ms["fpfh_hue"].append(t)
            crh_max[key] = max(crh_max[key], float(np.abs(c - np.asarray(res["crh"])).max()))
            if not quick or idx % 4 == 0:
                t0 = time.perf_counter()
                values = fpfh(p, n, radius=0.03)
                if key == "file_normals":
                    ms["fpfh"].append((time.perf_counter() - t0) * 1000)
                mean = values[np.isfinite(values).all(axis=1)].astype(np.float64).mean(axis=0)
                fpfh_max[key] = max(fpfh_max[key], float(np.abs(mean - np.asarray(res["fpfh_mean"])).max()))
                n_fpfh += key == "file_normals"
    frac2 = float(np.mean(np.concatenate(within2)))
    samples = _samples()
    total_bins = len(views) * 308

    # chi-square scan of a 1000-view database
    rng = np.random.default_rng(0)
    db = np.abs(rng.normal(size=(1000, 308))).astype(np.float32)
    chi_ms, _ = _best_ms(lambda: chi_square_many(db[7], db), repeats=50)
    # organised normals on whole 640x480 scenes
    scenes = [read_pcd(DATA / "mosd" / "learn" / f"learn{i}.pcd") for i in range(0, 45, 9)]
    org_ms = [_best_ms(lambda f=f: organized_normals(f.points, f.shape))[0] for f in scenes]

    load_after = os.getloadavg()[0]
    anchor = json.loads((REFERENCE / "anchor_views_8.json").read_text())["closed_pcl"]
    pcl_train = anchor["ms_train_per_view"]
    pcl_knn = anchor["ms_per_view"]["ms_knn"]["median"]

    lines = ["## Descriptors (`kinrec.features`)", "",
             f"{len(views)} VFH views ({np.mean([len(v['points']) for v in views]):.0f} points on average), "
             "best of 3 runs per view (FPFH: one run"
             + (f", {n_fpfh} views" if quick else "") + f"); 1-minute load average {load_before:.1f} before, "
             f"{load_after:.1f} after (2 cores shared with other jobs inflate wall times).", "",
             "| step | median ms | p90 ms |", "|---|---|---|"]
    for name, label in (("normals", "normals, r = 0.015 m (`estimate_normals`)"),
                        ("vfh", "VFH, paper binning"), ("vfh_pcl", "VFH, PCL 1.13 binning"),
                        ("crh", "CRH"), ("fpfh_hue", "FPFH+hue (hue histogram + VFH bins)"),
                        ("fpfh", "per-point FPFH, r = 0.03 m")):
        med, p90 = median_p90(ms[name])
        lines.append(f"| {label} | {med:.2f} | {p90:.2f} |")
        print(f"{label}: median {med:.2f} ms, p90 {p90:.2f} ms")
    med, p90 = median_p90(org_ms)
    lines.append(f"| organised normals, whole 640x480 scene (`organized_normals`, 5 mOSD scenes) | {med:.1f} "
                 f"| {p90:.1f} |")
    lines.append(f"| chi-square, one query against 1000 x 308 (`chi_square_many`) | {chi_ms:.2f} | |")
    lines += ["", f"PCL 1.13 on the same views (`anchor_views_8.json`, one thread): {pcl_train:.1f} ms per "
              f"training view (load, normals, VFH, CRH, 5 mm voxels), median {pcl_knn:.1f} ms for load + "
              "normals + VFH + kNN.", "",
              "Exactness against PCL 1.13 (same normals as PCL: the file's, or PCL's estimated ones):", "",
              f"| VFH | bins off by > 1e-3 (of {total_bins}) | bit-identical bins | max abs diff |",
              "|---|---|---|---|"]
    for (key, binning), off in vfh_off.items():
        field = "vfh" if binning == "pcl" else "vfh_paper"
        lines.append(f"| `{field}`, {key.replace('_', ' ')} | {off} | {vfh_exact[key, binning]} | "
                     f"{vfh_max[key, binning]:.2g} |")
        print(f"{field} {key}: {off} bins off, {vfh_exact[key, binning]} identical, "
              f"max {vfh_max[key, binning]:.3g}")
    lines += ["",
              f"- CRH: max abs error {crh_max['file_normals']:.2g} (file normals), "
              f"{crh_max['estimated_normals']:.2g} (estimated normals).",
              f"- FPFH mean (`fpfh_mean`): max abs error {fpfh_max['file_normals']:.2g} (file normals), "
              f"{fpfh_max['estimated_normals']:.2g} (estimated normals)"
              + (f", over {n_fpfh} views." if quick else "."),
              f"- PCL's samples (`milk.pcd`, `bun0.pcd`, {samples['n']} normal sets): {samples['off']} VFH "
              f"bins off by > 1e-3 (both binnings), CRH max abs error {samples['crh']:.2g}.",
              f"- Normals vs PCL's `NormalEstimation`: {100 * frac2:.4f}% of points within 2 degrees "
              f"(worst view {100 * worst_view:.2f}%); the same points get NaN normals in "
              f"{nan_agree}/{len(views)} views."]
    print(f"crh max {crh_max}, fpfh max {fpfh_max}, normals within 2 deg {frac2:.5f} "
          f"(worst {worst_view:.4f}), nan agree {nan_agree}/{len(views)}, chi {chi_ms:.3f} ms, "
          f"organised {[round(x) for x in org_ms]} ms")
    write_section("features", "\n".join(lines))


if __name__ == "__main__":
    main()
