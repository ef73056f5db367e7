"""Table-top segmentation on the 45 mOSD learn scenes: object F1 per method and time per frame, beside PCL.

Scoring (reference README section 6): a ground-truth object (its ``mask_labels`` in the PCD ``label``
field) and a predicted object match at pixel IoU >= 0.5 over the valid pixels, one-to-one. PCL's two
figures are scored the same way from its label PNGs in ``../shared/reference``; its times are its JSONs'
``ms.total`` (one run per scene in a fresh process). kinrec's time is the wall clock of ``segment()``
from the loaded frame to the object list, single process and (like PCL's run) one thread, after one
warm-up call; the per-scene figure is the median of ``REPEATS`` runs (robust to a run disturbed by
other jobs, without picking the luckiest one).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # before Open3D loads: one thread, as PCL's reference run

import dataclasses
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import DATA, REFERENCE, median_p90, need_shared, write_section  # noqa: E402
from _segment_score import GROUPS, Counts, group_of, score_scene  # noqa: E402

from kinrec.io.pcd import read_pcd  # noqa: E402
from kinrec.segment import SegmentConfig, segment  # noqa: E402

METHODS = ("auto", "plane", "tables")
PCL = {"PCL dominant plane (section 2)": "mosd_segment",
       "PCL supervoxels + LCCP (section 6)": "mosd_segment_best"}
REPEATS = 5
ABLATIONS = {
    "no crease cuts (crease_angle 179)": {"crease_angle": 179.0},
    "no occluder re-joining": {"occluded_fraction": 1.01},
    "no container re-joining": {"container_max_radius": 0.0},
    "no nested re-joining": {"nested_fraction": 1.01},
    "no handle re-joining (join_distance, attach_distance 0)": {"join_distance": 0.0, "attach_distance": 0.0},
    "crease_angle 30": {"crease_angle": 30.0},
    "crease_angle 55": {"crease_angle": 55.0},
    "depth_jump 0.008": {"depth_jump": 0.008},
    "depth_jump 0.018": {"depth_jump": 0.018},
    "occluded_fraction 0.6": {"occluded_fraction": 0.6},
    "join_top_tolerance 0.02": {"join_top_tolerance": 0.02},
}
N_SCENES = 45


def _scores(pred_of_scene: dict[int, np.ndarray], labels: dict[int, np.ndarray],
            gt: dict) -> tuple[Counts, dict[str, Counts]]:
    total, groups = Counts(), {g: Counts() for g in GROUPS}
    for i, pred in pred_of_scene.items():
        c = score_scene(pred, labels[i], [o["mask_labels"] for o in gt[f"learn{i}"]["objects"]])
        total += c
        groups[group_of(i)] += c
    return total, groups


def main() -> None:
    need_shared()
    load = os.getloadavg()[0]  # other jobs on the machine slow every figure down
    gt = json.loads((DATA / "mosd" / "groundtruth_learn.json").read_text())["scenes"]
    frames, labels = {}, {}
    for i in range(N_SCENES):
        frame = read_pcd(DATA / "mosd" / "learn" / f"learn{i}.pcd")
        labels[i], frame.labels = frame.labels, None  # the segmenters never see the ground truth
        frames[i] = frame
    rows = []
    for name, folder in PCL.items():
        preds = {i: cv2.imread(str(REFERENCE / folder / f"learn{i}_labels.png"), cv2.IMREAD_UNCHANGED)
                 for i in range(N_SCENES)}
        ms = [json.loads((REFERENCE / folder / f"learn{i}.json").read_text())["ms"]["total"]
              for i in range(N_SCENES)]
        rows.append((name, *_scores(preds, labels, gt), *median_p90(ms)))
    stage_ms = {}
    for method in METHODS:
        segment(frames[0], method)  # warm-up: imports, Open3D and OpenCV first calls
        preds, ms, stages = {}, [], []
        for i in range(N_SCENES):
            runs = []
            for _ in range(REPEATS):
                t0 = time.perf_counter()
                seg = segment(frames[i], method)
                runs.append((time.perf_counter() - t0) * 1e3)
            ms.append(float(np.median(runs)))
            stages.append(seg.ms)
            preds[i] = seg.label_image(frames[i].shape)
        stage_ms[method] = {k: float(np.median([s.get(k, 0.0) for s in stages])) for k in stages[0]}
        rows.append((f"kinrec `{method}`", *_scores(preds, labels, gt), *median_p90(ms)))
        print(f"{method}: F1 {rows[-1][1].f1:.3f}, median {rows[-1][3]:.1f} ms", flush=True)

    lines = ["## Table-top segmentation (mOSD learn, 45 scenes, 112 objects)", "",
             "Object-level F1 (IoU >= 0.5 over valid pixels, one-to-one), precision and recall, per scene "
             "group (F1), the mean over ground-truth objects of the IoU of the best-overlapping predicted "
             "object, and time per 640x480 frame from the loaded frame to the object list (load average "
             f"{load:.1f} on {os.cpu_count()} cores when the timing started).", "",
             "| method | F1 | precision | recall | boxes | stacked | occluded | cylindric | mean IoU "
             "| median ms | p90 ms |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, total, groups, med, p90 in rows:
        lines.append(f"| {name} | {total.f1:.3f} | {total.precision:.3f} | {total.recall:.3f} | "
                     + " | ".join(f"{groups[g].f1:.3f}" for g in GROUPS)
                     + f" | {total.mean_iou:.3f} | {med:.1f} | {p90:.1f} |")
    lines += ["", "Median stage times (ms) per kinrec method:", ""]
    for method, st in stage_ms.items():
        lines.append(f"- `{method}`: " + ", ".join(f"{k} {v:.1f}" for k, v in st.items()))
    lines += ["", "`auto` with one part switched off (F1 / precision / recall), and with its main thresholds "
              "moved (F1):", ""]
    for label, change in ABLATIONS.items():
        cfg = dataclasses.replace(SegmentConfig(), **change)
        total, _ = _scores({i: segment(frames[i], "auto", cfg).label_image(frames[i].shape)
                            for i in range(N_SCENES)}, labels, gt)
        lines.append(f"- {label}: {total.f1:.3f} / {total.precision:.3f} / {total.recall:.3f}")
    lines += ["", "PCL times are one run per scene in a fresh process (first-call costs included) on a "
              f"2-core Xeon VM; kinrec's are the median of {REPEATS} runs per scene after one warm-up "
              "call, in one process with one thread. The `auto` parameters were chosen on these same "
              "learn scenes (as PCL's LCCP settings were); no test scenes are available here to check how "
              "well they carry over."]
    markdown = "\n".join(lines)
    print(markdown)
    write_section("segment", markdown)


if __name__ == "__main__":
    main()
