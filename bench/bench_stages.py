"""Per-stage time of each recogniser on whole 640x480 frames, in the form of Neves et al.'s Table III
(voxel, pre-processing, segmentation, clustering, projection, classification, total).

Database: every annotated object of ``mosd/learn`` (112 views). Frames: the 11 ``mosd/dev`` scenes
(cluttered; the database never saw them) and the first 15 learn scenes, each recognised end to end
(``Recognizer.recognize``: kinrec's ``auto`` segmentation, describing, naming). One thread
(``OMP_NUM_THREADS=1``, OpenCV single-threaded), the median over frames of the median of 3 runs per
frame after one warm-up. kinrec's stages map onto the paper's columns as follows:

- voxel: kinrec's ``auto`` segmentation works on the organised full-resolution frame (no voxel grid:
  0 by construction); the ``plane`` method's voxel stage is in the segmentation section.
- pre-processing: ``describe`` (each object's descriptors for the method: normals, histograms,
  keypoints);
- segmentation: the table (``plane``, ``prism``; ``project``/``unproject`` for unorganised frames);
- clustering: the objects on it (``creases``, ``grow``, ``rejoin``, ``fill``, ``objects``);
- projection: cluster -> image ROI and mask (the image pipelines' ``projection``; inside
  ``describe`` for the 3D ones);
- classification: the rest of the pipeline's ``recognize`` (matching, alignment, verification).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import DATA, load_average, need_shared, write_section  # noqa: E402

SEGMENTATION = ("plane", "prism", "project", "unproject")
CLUSTERING = ("creases", "grow", "rejoin", "fill", "objects")
METHODS = ("vfh", "fpfh-hue", "hough", "color-hist", "sift", "orb")
COLUMNS = ("voxel", "pre-processing", "segmentation", "clustering", "projection", "classification", "total")
REPEAT = 3
N_LEARN = int(os.environ.get("KINREC_STAGES_LEARN", "15"))  # learn frames (a quick look: fewer)
N_DEV = int(os.environ.get("KINREC_STAGES_DEV", "11"))


def stage_times(result) -> dict[str, float]:  # noqa: ANN001
    """One ``RecognitionResult``'s milliseconds in the paper's columns."""
    seg = result.segmentation.ms if result.segmentation is not None else {}
    projection = sum(d.ms.get("projection", 0.0) for d in result.detections)
    out = {
        "voxel": 0.0,
        "pre-processing": result.ms.get("describe", 0.0),
        "segmentation": sum(seg.get(k, 0.0) for k in SEGMENTATION),
        "clustering": sum(seg.get(k, 0.0) for k in CLUSTERING),
        "projection": projection,
        "classification": max(0.0, result.ms.get("recognize", 0.0) - projection),
        "total": result.ms.get("total", 0.0),
    }
    return out


def frames() -> list[tuple[str, object]]:
    from kinrec.io import load_frame

    dev = sorted((DATA / "mosd" / "dev").glob("*.pcd"))[:N_DEV]
    learn = sorted((DATA / "mosd" / "learn").glob("*.pcd"), key=lambda p: int(p.stem.lstrip("learn")))[:N_LEARN]
    return [("dev", load_frame(p)) for p in dev] + [("learn", load_frame(p)) for p in learn]


def main() -> None:
    need_shared()
    import cv2

    from kinrec.recognize import make_recognizer
    from kinrec.recognize.training import build_models, describe_jobs, jobs_from_groundtruth

    cv2.setNumThreads(1)
    load_before = load_average()
    jobs = jobs_from_groundtruth(DATA / "mosd" / "groundtruth_learn.json", DATA / "mosd" / "learn")
    models = build_models(describe_jobs(jobs, n_jobs=2).records)
    scenes = frames()
    rows: dict[tuple[str, str], dict[str, float]] = {}
    for method in METHODS:
        rec = make_recognizer(method, models)
        per_split: dict[str, list[dict[str, float]]] = {"dev": [], "learn": []}
        for split, frame in scenes:
            rec.recognize(frame)  # warm-up (first-call costs, index builds)
            runs = []
            for _ in range(REPEAT):
                runs.append(stage_times(rec.recognize(frame)))
            per_split[split].append({c: statistics.median(r[c] for r in runs) for c in COLUMNS})
        for split, per_frame in per_split.items():
            rows[(method, split)] = {c: statistics.median(f[c] for f in per_frame) for c in COLUMNS}
        print(method, {k: round(v, 1) for k, v in rows[(method, "dev")].items()}, flush=True)
    load_after = load_average()

    lines = ["## Stage times per frame, in the form of Neves et al.'s Table III", "",
             __doc__.split("\n\n", 1)[1].strip(), "",
             f"Wall-clock ms (`time.perf_counter`), {len([s for s in scenes if s[0] == 'dev'])} dev frames "
             f"and {len([s for s in scenes if s[0] == 'learn'])} learn frames; {load_before} before, "
             f"{load_after} after. Each column's median is over frames, so the columns need not add up "
             "to the total's median.", "",
             "| method | frames | " + " | ".join(COLUMNS) + " |",
             "|---|---|" + "---|" * len(COLUMNS)]
    for (method, split), r in rows.items():
        lines.append(f"| `{method}` | {split} | " + " | ".join(f"{r[c]:.1f}" for c in COLUMNS) + " |")
    lines += ["", "For comparison (issue 9): the C++ 2D image pipeline of seed 004 reports 41–56 ms per whole "
              "frame; the Hough paper 0.36 s per iteration."]
    write_section("stages", "\n".join(lines))


if __name__ == "__main__":
    t = time.perf_counter()
    main()
    print(f"bench_stages: {time.perf_counter() - t:.0f} s")
