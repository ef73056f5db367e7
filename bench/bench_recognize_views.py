"""Instance recognition on the 8 real vfh_views objects (even views train, odd test), as PCL's
reference run in ../shared/reference/anchor_views_8.json: closed set, unknown objects (2 held out),
training throughput and time per pre-segmented view."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import DATA, REFERENCE, median_p90, need_shared, write_section  # noqa: E402

from kinrec.evaluate.metrics import roc_auc  # noqa: E402
from kinrec.io import load_frame  # noqa: E402
from kinrec.recognize import make_recognizer  # noqa: E402
from kinrec.recognize.registry import method_descriptors  # noqa: E402
from kinrec.recognize.training import ViewJob, build_models, describe_jobs  # noqa: E402

TRAINED_FOR = ("vfh", "fpfh-hue")
"""The methods this section scores: training describes their keys only (``kinrec train --methods
vfh,fpfh-hue``), the work training did on 2026-12-15; every method's cost is in the train section."""


def object_views(jobs: list[ViewJob]) -> dict[str, bool]:
    """Whether each view shows its folder's object: each folder also holds other clusters of the
    same scenes (other objects on the table, cluster_1, ...). The folder's object sits on the
    turntable, so its views' centroids agree; a view more than 5 cm from the folder's median
    centroid is another object's cluster (the same distractors recur under several folders)."""
    cents = {str(j.path): load_frame(j.path, drop_nan=True).points.mean(axis=0) for j in jobs}
    out = {}
    for name in {j.name for j in jobs}:
        mine = [str(j.path) for j in jobs if j.name == name]
        med = np.median([cents[p] for p in mine], axis=0)
        out.update({p: bool(np.linalg.norm(cents[p] - med) < 0.05) for p in mine})
    return out


def distractor_neighbours(train: list[ViewJob], test: list[ViewJob], own: dict[str, bool]) -> dict[str, float]:
    """For each other-cluster test view, its nearest training view by VFH (chi-square): how often that
    is another folder's other-cluster view (the same distractor filed under another name), and the
    median distance to it. Evidence that these labels cannot be learned from shape."""
    from kinrec.features import chi_square_many

    tr = describe_jobs(train, n_jobs=2, keys=("vfh",)).records
    te = describe_jobs([j for j in test if not own[str(j.path)]], n_jobs=2, keys=("vfh",)).records
    h_train = np.stack([r.descriptors["vfh"] for r in tr])
    other_folder = same_folder = 0
    dists = []
    for r in te:
        d = chi_square_many(r.descriptors["vfh"], h_train)
        near = tr[int(np.argmin(d))]
        dists.append(float(d.min()))
        same_folder += near.name == r.name
        other_folder += near.name != r.name and not own[near.source]
    return {"n": len(te), "other_folder_distractor": other_folder, "same_folder": same_folder,
            "median_distance": float(np.median(dists))}


def split_views() -> tuple[list[ViewJob], list[ViewJob]]:
    train, test = [], []
    for obj in sorted(p for p in (DATA / "vfh_views").iterdir() if p.is_dir()):
        views = sorted(f for f in obj.glob("*_nxyz.pcd"))
        for i, f in enumerate(views):
            (train if i % 2 == 0 else test).append(ViewJob(obj.name, obj.name, "", f))
    return train, test


def run(method: str = "vfh", held_out: tuple[str, ...] = ()) -> dict:
    train, test = split_views()
    train = [j for j in train if j.name not in held_out]
    t0 = time.perf_counter()
    trained = describe_jobs(train, n_jobs=2, keys=method_descriptors(TRAINED_FOR))
    t_train = time.perf_counter() - t0
    models = build_models(trained.records, methods=(method,))
    rec = make_recognizer(method, models)
    frames = [(j, load_frame(j.path)) for j in test]
    rec.recognize(frames[0][1], segment=False)  # warm-up (imports, first-call costs)
    rows = []
    for job, frame in frames:
        t = time.perf_counter()
        det = rec.recognize(frame, segment=False).detections[0]
        ms = (time.perf_counter() - t) * 1e3
        knn = det.hypotheses[0].name if det.hypotheses else "unknown"
        rows.append({"truth": job.name, "predicted": det.name, "knn": knn, "confidence": det.confidence,
                     "distance": det.distance, "ms": ms, "known": job.name not in held_out})
    return {"rows": rows, "views_per_s": len(train) / t_train, "n_train": len(train)}


def _acc(rows: list[dict], key: str = "predicted", sel: list[bool] | None = None) -> float:
    chosen = [r for i, r in enumerate(rows) if sel is None or sel[i]]
    return float(np.mean([r[key] == r["truth"] for r in chosen])) if chosen else float("nan")


def main() -> None:
    need_shared()
    ref = json.loads((REFERENCE / "anchor_views_8.json").read_text())
    held = tuple(ref["held_out_for_unknown"])
    train, test = split_views()
    own = object_views(train + test)
    is_own = [own[str(j.path)] for j in test]
    nn = distractor_neighbours(train, test, own)
    closed = run("vfh")
    rows = closed["rows"]
    med, p90 = median_p90([r["ms"] for r in rows])
    openset = run("vfh", held)
    orow = openset["rows"]
    auc = roc_auc([r["confidence"] for r in orow], [r["known"] for r in orow])
    auc_own = roc_auc([r["confidence"] for r, o in zip(orow, is_own) if o],
                      [r["known"] for r, o in zip(orow, is_own) if o])
    auc_dist = roc_auc([-r["distance"] for r in orow], [r["known"] for r in orow])
    fh = run("fpfh-hue")["rows"]
    pcl = ref["closed_pcl"]
    n_own = sum(is_own)
    figures = {
        "acc": _acc(rows), "acc_knn": _acc(rows, "knn"), "acc_own": _acc(rows, sel=is_own),
        "acc_other": _acc(rows, sel=[not o for o in is_own]), "auc": auc, "auc_own": auc_own,
        "auc_dist": auc_dist, "acc_fh": _acc(fh), "ms_med": med, "ms_p90": p90,
        "views_per_s": closed["views_per_s"],
    }
    for k, v in figures.items():
        print(f"{k:12s} {v:.3f}")
    pcl_knn, pcl_icp = pcl["knn"]["accuracy"], pcl["icp"]["accuracy"]
    pcl_ms = pcl["ms_per_view"]
    lines = [
        "## Instance recognition — vfh_views (8 real objects, even views train, odd test)",
        "",
        f"66 test views; {n_own} show their folder's own object. The other {66 - n_own} are *other "
        "clusters of the same scenes* (cluster_1, ... : other objects on the table, 5 cm or more from "
        "the folder's object), labelled with the folder's name although the same physical objects recur "
        "under several folders. No recogniser can name those by their shape; PCL's 0.45 is the same "
        "ceiling (it names the object views and misses the rest). Measured: of these "
        f"{nn['n']} views, {nn['other_folder_distractor']} have as their nearest training view (VFH, "
        f"chi-square, median distance {nn['median_distance']:.1f}) an other-cluster view filed under "
        f"*another* folder, and {nn['same_folder']} one of their own folder.",
        "",
        "| figure | kinrec | PCL 1.13 (`anchor_views_8.json`) |",
        "|---|---|---|",
        f"| `vfh` top-1 accuracy, all 66 test views | **{figures['acc']:.3f}** | kNN {pcl_knn:.3f}, "
        f"after CRH+ICP {pcl_icp:.3f} |",
        f"| `vfh` top-1 accuracy on the {n_own} views of the folder's own object | **{figures['acc_own']:.3f}** "
        "| — |",
        f"| `vfh` top-1 accuracy on the {66 - n_own} other-cluster views | {figures['acc_other']:.3f} | — |",
        f"| nearest neighbour alone (chi-square, paper binning) | {figures['acc_knn']:.3f} | {pcl_knn:.3f} |",
        f"| known-vs-unknown AUC, 2 objects held out (confidence) | **{auc:.3f}** | "
        f"{ref['unknown_pcl']['auc']:.3f} (distance) |",
        f"| the same AUC on object views only | {auc_own:.3f} | — |",
        f"| the same AUC by chi-square distance alone | {auc_dist:.3f} | {ref['unknown_pcl']['auc']:.3f} |",
        f"| `fpfh-hue` top-1 accuracy (blue channel is noise on this set) | {figures['acc_fh']:.3f} | — |",
        f"| time per pre-segmented view (load excluded), median / p90 | {med:.1f} / {p90:.1f} ms | "
        f"median {pcl_ms['ms_view']['median']:.0f} / p90 {pcl_ms['ms_view']['p90']:.0f} ms |",
        f"| training throughput (2 processes: load, voxel, normals, the descriptors of "
        f"`--methods {','.join(TRAINED_FOR)}`; every method: the training speed section) | "
        f"{closed['views_per_s']:.0f} views/s | {1000 / pcl['ms_train_per_view']:.0f} views/s |",
    ]
    write_section("recognize_views", "\n".join(lines))


if __name__ == "__main__":
    main()
