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

from kinrec.evaluate.metrics_simple import roc_auc  # noqa: E402
from kinrec.io import load_frame  # noqa: E402
from kinrec.recognize import make_recognizer  # noqa: E402
from kinrec.recognize.training import ViewJob, build_models, describe_jobs  # noqa: E402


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
    trained = describe_jobs(train, n_jobs=2)
    t_train = time.perf_counter() - t0
    models = build_models(trained.records)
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


def main() -> None:
    need_shared()
    ref = json.loads((REFERENCE / "anchor_views_8.json").read_text())
    held = tuple(ref["held_out_for_unknown"])
    closed = run("vfh")
    rows = closed["rows"]
    acc = float(np.mean([r["predicted"] == r["truth"] for r in rows]))
    acc_knn = float(np.mean([r["knn"] == r["truth"] for r in rows]))
    med, p90 = median_p90([r["ms"] for r in rows])
    openset = run("vfh", held)
    orow = openset["rows"]
    auc = roc_auc([r["confidence"] for r in orow], [r["known"] for r in orow])
    known = [r for r in orow if r["known"]]
    known_acc = float(np.mean([r["predicted"] == r["truth"] for r in known]))
    fh = run("fpfh-hue")["rows"]
    acc_fh = float(np.mean([r["predicted"] == r["truth"] for r in fh]))
    pcl = ref["closed_pcl"]
    print(f"vfh closed top-1 {acc:.3f} (kNN alone {acc_knn:.3f}); PCL kNN {pcl['knn']['accuracy']:.3f}, "
          f"ICP {pcl['icp']['accuracy']:.3f}")
    print(f"unknown AUC {auc:.3f} (PCL {ref['unknown_pcl']['auc']:.3f}); known accuracy {known_acc:.3f}")
    print(f"per view median {med:.1f} ms p90 {p90:.1f} ms; training {closed['views_per_s']:.0f} views/s")
    print(f"fpfh-hue closed top-1 {acc_fh:.3f}")
    pcl_ms = pcl["ms_per_view"]
    md = f"""## Instance recognition — vfh_views (8 real objects, even views train, odd test)

| figure | kinrec | PCL 1.13 (`anchor_views_8.json`) |
|---|---|---|
| `vfh` top-1 accuracy, closed set (66 test views) | **{acc:.3f}** | kNN {pcl['knn']['accuracy']:.3f}, after CRH+ICP {pcl['icp']['accuracy']:.3f} |
| kNN alone (first neighbour) | {acc_knn:.3f} | {pcl['knn']['accuracy']:.3f} |
| known-vs-unknown AUC (2 objects held out) | **{auc:.3f}** | {ref['unknown_pcl']['auc']:.3f} |
| accuracy on the 51 known views (open set, no threshold) | {known_acc:.3f} | {ref['unknown_pcl']['known_accuracy_icp_no_threshold']:.3f} |
| `fpfh-hue` top-1 accuracy (colour is noise on this set) | {acc_fh:.3f} | — |
| time per pre-segmented view, median / p90 | {med:.1f} / {p90:.1f} ms | {json.dumps(pcl_ms)} |
| training throughput (2 processes, load + normals + descriptors) | {closed['views_per_s']:.0f} views/s | {1000 / pcl['ms_train_per_view']:.0f} views/s ({pcl['ms_train_per_view']} ms/view) |
"""
    write_section("recognize_views", md)


if __name__ == "__main__":
    main()
