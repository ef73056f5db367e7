"""End-to-end speed on the 45 real mOSD learn scenes: segment, describe, name (one process), and a
1,000-view database kNN query. Accuracy figures are in the evaluate section (leave one scene out)."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import DATA, REFERENCE, median_p90, need_shared, write_section  # noqa: E402

from kinrec.io import load_frame  # noqa: E402
from kinrec.recognize import make_recognizer, method_names  # noqa: E402
from kinrec.recognize.knn import nearest_views  # noqa: E402
from kinrec.recognize.training import build_models, describe_jobs, jobs_from_groundtruth  # noqa: E402


def main() -> None:
    need_shared()
    gt = DATA / "mosd" / "groundtruth_learn.json"
    scenes = DATA / "mosd" / "learn"
    jobs = jobs_from_groundtruth(gt, scenes)
    t0 = time.perf_counter()
    trained = describe_jobs(jobs, n_jobs=2)
    t_train = time.perf_counter() - t0
    models = build_models(trained.records)
    stages: dict[str, list[float]] = {}
    for method in method_names():  # every registered pipeline
        rec = make_recognizer(method, models)
        rec.recognize(load_frame(scenes / "learn0.pcd"))  # warm-up: first-call costs
        for path in sorted(scenes.glob("learn*.pcd"), key=lambda p: int(p.stem[5:])):
            frame = load_frame(path)
            res = rec.recognize(frame)
            for k, v in res.ms.items():
                stages.setdefault(f"{method}:{k}", []).append(v)
    # A 1,000-view database: the 112 real views repeated with small noise.
    rng = np.random.default_rng(0)
    big = np.concatenate([models.descriptors["vfh"]] * 9)[:1000]
    big = np.abs(big + rng.normal(0, 0.2, big.shape)).astype(np.float32)
    q = models.descriptors["vfh"][3]
    times = []
    for _ in range(200):
        t = time.perf_counter()
        nearest_views(q, big)
        times.append((time.perf_counter() - t) * 1e3)
    knn_med, knn_p90 = median_p90(times)
    pcl = json.loads((REFERENCE / "anchor_scenes_learn_loso.json").read_text())
    rows = []
    for key, vals in stages.items():
        med, p90 = median_p90(vals)
        rows.append(f"| {key.replace(':', ' / ')} | {med:.1f} | {p90:.1f} |")
        print(f"{key:24s} median {med:7.1f} ms  p90 {p90:7.1f} ms")
    print(f"kNN over 1,000 views: median {knn_med:.3f} ms; training {len(jobs) / t_train:.1f} views/s")
    ms_pcl = {k: v["median"] for k, v in pcl["ms_per_scene"].items()}
    md = "\n".join([
        "## End-to-end speed — 45 mOSD learn scenes (640x480), one process",
        "",
        "Database: the 112 annotated objects of all 45 scenes. Per scene, from loaded frame to named "
        "objects (PCL's pipeline: median 1.6 s, p90 2.9 s per scene, ICP 1.1 s and normals 0.34 s of it; "
        "`anchor_scenes_learn_loso.json`).",
        "",
        "| pipeline / stage | median ms | p90 ms |",
        "|---|---|---|",
        *rows,
        "",
        f"- kNN query (chi-square, exact linear scan) over a 1,000-view database: median {knn_med:.3f} ms, "
        f"p90 {knn_p90:.3f} ms.",
        f"- Training on the 112 annotated objects (load, mask, voxel, normals, descriptors; 2 processes): "
        f"{len(jobs) / t_train:.1f} views/s.",
        f"- PCL medians per stage (ms): {json.dumps(ms_pcl)}",
    ])
    write_section("recognize_scenes", md)


if __name__ == "__main__":
    main()
