"""Table-top segmentation on mOSD learn (45 scenes) and dev (11 cluttered scenes): object F1 per method and
time per frame, beside PCL, and a leave-one-group-out table of how the one colour parameter chosen on the
other groups carries over to each group.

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
import hashlib
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import DATA, REFERENCE, RESULTS, median_p90, need_shared, write_section  # noqa: E402
from _segment_score import (  # noqa: E402
    ALL_GROUPS,
    DEV_GROUPS,
    DEV_SCENES,
    GROUPS,
    LEARN_SCENES,
    Counts,
    group_of,
    score_scene,
)

from kinrec.frame import Intrinsics  # noqa: E402
from kinrec.io.pcd import read_pcd  # noqa: E402
from kinrec.segment import SegmentConfig, segment, timing  # noqa: E402

METHODS = ("auto", "plane", "tables")
PCL = {"PCL dominant plane (section 2)": "mosd_segment",
       "PCL supervoxels + LCCP (section 6)": "mosd_segment_best"}
REPEATS = 3
# The two parameters set for clutter (SegmentConfig.colour_similarity, handle_max_area): chosen on learn
# alone, on learn + dev, and group by group in the leave-one-group-out table.
GRID = [{"colour_similarity": c, "handle_max_area": a} for c in (0.0, 0.2, 0.3, 0.4)
        for a in (0.0008, 0.0015, 0.003)]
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
    "no colour test when re-joining (colour_similarity 0)": {"colour_similarity": 0.0},
    "no colour split (colour_split_distance 0)": {"colour_split_distance": 0.0},
    "colour split at delta E 40, cover 0.85": {"colour_split_distance": 40.0, "colour_split_cover": 0.85},
    "hull margin 8 cm (hull_margin 0.08)": {"hull_margin": 0.08},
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
              "learn scenes (as PCL's LCCP settings were), except `colour_similarity` and `handle_max_area` (chosen "
              "on learn + dev, see the dev section). The colour split's two thresholds were chosen on learn "
              "among four settings (delta E 40 or 70, cover 0.85 or 0.95: learn F1 0.949, 0.966, 0.982, "
              "0.987); dev was looked at too (0.929 to 0.950). Its outline rule (`colour_split_outline` 0.25: "
              "each colour must run along the piece's outline, so a print band inside one face is not "
              "split off) came from rendered synthetic scenes, where a book's title band was named a "
              "second book; measured there before it was set: two boxes side by side score 0.6-0.75, print "
              "bands 0-0.13. It changes no split on learn and one on dev (test46; dev F1 unchanged, the "
              "dev labels' digest changed from `637998bd2758ca27`)."]
    lines += dev_section(frames, labels, gt)
    lines += new_parameters_section(frames, labels, gt)
    lines += speed_section()
    markdown = "\n".join(lines)
    print(markdown)
    write_section("segment", markdown)


def _timed(frame, method: str, cfg: SegmentConfig | None = None):
    """(segmentation, median ms of REPEATS runs)."""
    runs = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        seg = segment(frame, method, cfg)
        runs.append((time.perf_counter() - t0) * 1e3)
    return seg, float(np.median(runs))


def _pcl_dev_labels(folder: str, scene: str, frame) -> np.ndarray:
    """(N,) PCL's object id per point of a dev scene, from its label PNG; an unorganised scene's points
    are put on the Kinect grid the reference run re-organised them by (fx = fy = 525, cx = 319.5,
    cy = 239.5)."""
    png = cv2.imread(str(REFERENCE / folder / f"{scene}_labels.png"), cv2.IMREAD_UNCHANGED).ravel()
    if frame.shape is not None:
        return png
    out = np.zeros(len(frame), dtype=np.int64)
    ok = frame.finite_mask
    uv = np.rint(Intrinsics().project(frame.points[ok])).astype(np.int64)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < 640) & (uv[:, 1] >= 0) & (uv[:, 1] < 480)
    idx = np.flatnonzero(ok)[inside]
    out[idx] = png[uv[inside, 1] * 640 + uv[inside, 0]]
    return out


def dev_section(learn_frames: dict, learn_labels: dict, learn_gt: dict) -> list[str]:
    """The dev table (before and after the dev-driven choice) and the leave-one-group-out table."""
    gt = json.loads((DATA / "mosd" / "groundtruth_dev.json").read_text())["scenes"]
    frames, labels = {}, {}
    for s in DEV_SCENES:
        frame = read_pcd(DATA / "mosd" / "dev" / f"{s}.pcd")
        labels[s], frame.labels = frame.labels, None
        frames[s] = frame
    # Every scene of learn and dev by name, for the parameter grid.
    all_frames = {**{f"learn{i}": f for i, f in learn_frames.items()}, **frames}
    all_labels = {**{f"learn{i}": v for i, v in learn_labels.items()}, **labels}
    all_gt = {**learn_gt, **gt}

    def score(s: str, point_labels: np.ndarray) -> Counts:
        return score_scene(point_labels, all_labels[s], [o["mask_labels"] for o in all_gt[s]["objects"]])

    # Per scene and grid point, the scores.
    grid_counts = {}
    for k, change in enumerate(GRID):
        cfg = dataclasses.replace(SegmentConfig(), **change)
        for s, f in all_frames.items():
            grid_counts[k, s] = score(s, segment(f, "auto", cfg).point_labels(len(f)))
        print(f"{change}: scored", flush=True)

    def pooled(k: int, scenes) -> Counts:
        total = Counts()
        for s in scenes:
            total += grid_counts[k, s]
        return total

    def best(scenes) -> int:
        # Ties: the stricter colour test, then the smaller handle.
        return max(range(len(GRID)), key=lambda k: (pooled(k, scenes).f1, GRID[k]["colour_similarity"],
                                                    -GRID[k]["handle_max_area"]))

    def show(k: int) -> str:
        return ", ".join(f"{n} {v}" for n, v in GRID[k].items())

    learn_names = [f"learn{i}" for i in learn_frames]
    on_learn = best(learn_names)
    defaults = SegmentConfig()
    default = next(k for k, g in enumerate(GRID) if all(getattr(defaults, n) == v for n, v in g.items()))

    rows = []
    for name, folder in PCL.items():
        total, groups = Counts(), {g: Counts() for g in DEV_GROUPS}
        for s, f in frames.items():
            c = score(s, _pcl_dev_labels(folder, s, f))
            total += c
            groups[group_of(s)] += c
        ref = "anchor_segment_lccp_dev.json" if "LCCP" in name else "anchor_segment_plane_dev.json"
        ms = json.loads((REFERENCE / "mosd_dev" / ref).read_text())["overall"]["ms_total"]
        rows.append((name, total, groups, ms["median"], ms["p90"], ""))
    load = os.getloadavg()[0]
    variants = [(f"kinrec `auto`, {show(on_learn)} (chosen on learn)",
                 dataclasses.replace(SegmentConfig(), **GRID[on_learn])),
                (f"kinrec `auto`, {show(default)} (default; chosen on learn + dev)", SegmentConfig()),
                ("kinrec `auto`, default without the colour split",
                 dataclasses.replace(SegmentConfig(), colour_split_distance=0.0)),
                ("kinrec `auto`, default with an 8 cm hull margin (off by default: walls at the table's edge)",
                 dataclasses.replace(SegmentConfig(), hull_margin=0.08))]
    for name, cfg in [*variants, ("kinrec `plane`", None), ("kinrec `tables`", None)]:
        method = "auto" if cfg is not None else name.split("`")[1]
        segment(frames[DEV_SCENES[0]], method, cfg)  # warm-up
        total, groups, ms, paths = Counts(), {g: Counts() for g in DEV_GROUPS}, [], set()
        for s, f in frames.items():
            seg, t = _timed(f, method, cfg)
            c = score(s, seg.point_labels(len(f)))
            total += c
            groups[group_of(s)] += c
            ms.append(t)
            if f.shape is None:
                paths.add(seg.path if seg.projection is None else f"{seg.path} ({seg.projection.source})")
        rows.append((name, total, groups, *median_p90(ms), ", ".join(sorted(paths))))
        print(f"dev {name}: F1 {total.f1:.3f}", flush=True)

    lines = ["", "## Table-top segmentation on cluttered scenes (mOSD dev, 11 scenes, 113 objects)", "",
             "The dev scenes are of the two groups learn lacks (mixed: test44-54, complex: test56-64); test56 "
             "and test58 are stored unorganised. Same scoring as above; *under* counts ground-truth objects "
             "merged into a bigger prediction (one prediction holds at least half of the object), *over* "
             "those split over several predictions. Load average "
             f"{load:.1f} on {os.cpu_count()} cores when the dev timing started (other jobs shared the "
             "machine: kinrec's times are inflated by it; PCL's were measured on the idle machine).", "",
             "| method | F1 | precision | recall | mixed | complex | under | over | median ms | p90 ms "
             "| unorganised scenes read as |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, total, groups, med, p90, paths in rows:
        lines.append(f"| {name} | {total.f1:.3f} | {total.precision:.3f} | {total.recall:.3f} | "
                     + " | ".join(f"{groups[g].f1:.3f}" for g in DEV_GROUPS)
                     + f" | {total.under} | {total.over} | {med:.1f} | {p90:.1f} | {paths} |")
    from _synthetic_segment import synthetic_segment_line

    lines.append(synthetic_segment_line())  # rendered scenes (kinrec.render), clearly labelled synthetic
    lines += ["", "The two parameters set for clutter: `colour_similarity` (two level-topped pieces re-join "
              "across a seam or an occluder only if their hue histograms intersect this much) and "
              "`handle_max_area` (the largest floating piece that joins a body as its handle). Learn F1 / "
              "dev F1 / dev under-segmented per grid point:", ""]
    for k in range(len(GRID)):
        lv, dv = pooled(k, learn_names), pooled(k, DEV_SCENES)
        lines.append(f"- {show(k)}: {lv.f1:.3f} / {dv.f1:.3f} / {dv.under}")
    lines += ["", f"Chosen on learn alone: {show(on_learn)} (best learn F1; ties: the stricter colour test, "
              f"the smaller handle). The default, {show(default)}, was chosen after looking at dev (a "
              "dev-driven change); the list shows what it costs on learn.", "",
              "Leave one group out (6 groups of learn + dev): the grid point with the best pooled F1 on the "
              "other 5 groups (same ties), scored on the held-out group; every other parameter is the "
              "learn-chosen default.", "",
              "| held-out group | chosen on the other 5 | F1 on it | F1 with the default |", "|---|---|---|---|"]
    by_group = {g: [s for s in all_frames if group_of(s) == g] for g in ALL_GROUPS}
    held = Counts()
    for g in ALL_GROUPS:
        rest = [s for h in ALL_GROUPS if h != g for s in by_group[h]]
        k = best(rest)
        c = pooled(k, by_group[g])
        held += c
        lines.append(f"| {g} | {show(k)} | {c.f1:.3f} | {pooled(default, by_group[g]).f1:.3f} |")
    lines.append(f"| all (pooled) | | {held.f1:.3f} | {pooled(default, list(all_frames)).f1:.3f} |")
    return lines


# The colour split's k-means (SegmentConfig.colour_split_sample, colour_split_attempts): the previous
# setting first, the default (chosen on learn, ties broken on time and the synthetic row) among them.
KMEANS = [(2000, 2), (1000, 1), (500, 2), (500, 1), (250, 1)]
# The table model (SegmentConfig.table_warp_rounds, table_warp_min) and the number of supports.
TABLE_MODELS = {"plane only (table_warp_rounds 0)": {"table_warp_rounds": 0},
                "quadric, 1 round, applied from 3 mm": {"table_warp_rounds": 1, "table_warp_min": 0.003},
                "quadric, 3 rounds, applied from 3 mm": {"table_warp_rounds": 3, "table_warp_min": 0.003},
                "quadric, 3 rounds, applied from 5 mm (default)": {},
                "one support only (max_tables 1)": {"max_tables": 1}}


def new_parameters_section(learn_frames: dict, learn_labels: dict, learn_gt: dict) -> list[str]:
    """Learn and dev F1 of the settings added for issue 10's speed and table work: the k-means of the
    colour split (with the synthetic row and the grow stage's CPU time) and the table model."""
    gt = json.loads((DATA / "mosd" / "groundtruth_dev.json").read_text())["scenes"]
    dev = _mosd_frames("dev", DEV_SCENES)()
    dev_labels = {s: read_pcd(DATA / "mosd" / "dev" / f"{s}.pcd").labels for s in DEV_SCENES}

    def run(change: dict) -> tuple[Counts, Counts, float, int]:
        """(learn counts, dev counts, median CPU ms of the grow stage on dev, tables warped)."""
        import kinrec.segment.region as region

        cfg = dataclasses.replace(SegmentConfig(), **change)
        warped = [0]
        table_warp = region.table_warp

        def counting(*args):
            out = table_warp(*args)
            warped[0] += out is not None
            return out

        region.table_warp = counting
        clock = timing.CLOCK
        timing.CLOCK = time.process_time
        try:
            lv, dv, grow = Counts(), Counts(), []
            for i, f in learn_frames.items():
                lv += score_scene(segment(f, "auto", cfg).point_labels(len(f)), learn_labels[i],
                                  [o["mask_labels"] for o in learn_gt[f"learn{i}"]["objects"]])
            for s, f in dev.items():
                runs = [segment(f, "auto", cfg) for _ in range(REPEATS)]  # the grow stage's least CPU time
                seg = runs[-1]
                grow.append(min(r.ms.get("grow", 0.0) for r in runs))
                dv += score_scene(seg.point_labels(len(f)), dev_labels[s], [o["mask_labels"] for o in gt[s]["objects"]])
        finally:
            region.table_warp = table_warp
            timing.CLOCK = clock
        return lv, dv, float(np.median(grow)), warped[0]

    from _synthetic_segment import synthetic_segmentation

    lines = ["", "## Issue 10: the colour split's k-means and the table model (mOSD learn and dev)", "",
             "The colour split's 2-means ran on every k-th pixel of a piece, 2000-4000 of them, best of 2 "
             "runs; it was most of the `grow` stage on dev. Learn F1 / dev F1 / dev under-segmented / "
             "synthetic F1 (the rendered scenes of the dev table) / median over dev of the least CPU ms "
             f"of the `grow` stage in {REPEATS} runs, per sample size and runs:", ""]
    defaults = SegmentConfig()
    for n, att in KMEANS:
        change = {"colour_split_sample": n, "colour_split_attempts": att}
        lv, dv, grow, _ = run(change)
        syn = synthetic_segmentation(config=dataclasses.replace(SegmentConfig(), **change)).counts
        mark = " (default)" if (n, att) == (defaults.colour_split_sample, defaults.colour_split_attempts) else ""
        mark = " (before)" if (n, att) == KMEANS[0] else mark
        lines.append(f"- {n} pixels, {att} run(s){mark}: {lv.f1:.3f} / {dv.f1:.3f} / {dv.under} / {syn.f1:.3f} "
                     f"/ {grow:.1f} ms")
        print(f"k-means {n}x{att}: learn {lv.f1:.3f} dev {dv.f1:.3f}", flush=True)
    lines += ["", "Learn F1 is the same for every setting, so learn alone does not choose; 500 pixels and 2 runs "
              "was taken as the cheapest that leaves the synthetic row where it was (one run costs it 0.004 "
              "to 0.008). Dev was measured for every setting at the same time and does not separate them "
              "either (0.956-0.960). The labels change with the sample (learn's digest was `eee43f7bf8028003`, dev's "
              "`150a176a09f3a031` before), the scores do not.", "",
              "The table model: a table that is not flat (a warped top, a depth distortion lifting the far "
              "end) is followed by a quadric height field refitted to the points within `plane_distance` "
              "of the last fit (`table_warp`), used when it leaves the plane by more than `table_warp_min`. "
              "Learn F1 / dev F1 / dev under-segmented / tables (of 56) where the quadric was used:", ""]
    for label, change in TABLE_MODELS.items():
        lv, dv, _, warped = run(change)
        lines.append(f"- {label}: {lv.f1:.3f} / {dv.f1:.3f} / {dv.under} / {warped}")
        print(f"table model {label}: learn {lv.f1:.3f} dev {dv.f1:.3f}", flush=True)
    lines += ["", "mOSD's tables leave their plane by at most 4.3 mm (the quadric's largest offset over the "
              "table's points), so from 5 mm the plane is kept on every mOSD scene (labels point for point "
              "as before) and a flat table costs little more (the fit runs on the sampled points only: "
              "0.2-1 ms on the loaded machine); the "
              "quadric was set by the synthetic test `test_a_table_bent_up_far_away_stays_table` (the far half "
              "of a table bent up 2 cm, Kinect noise: with the plane only the risen strip is a third object of "
              "3349 table pixels, with the quadric there are 2 objects and no table pixel in them). A "
              "distance-dependent floor instead (objects from max(height_min, c z^2) up) was measured on the "
              "same scene: c = 0.006 (the Kinect model's half disparity step + 3 sigma) leaves 3148 table "
              "pixels in objects, c = 0.01 passes but costs dev F1 (0.942, 4 under-segmented; learn 0.987), "
              "so it is not kept. Several tables (`further_supports`, `max_tables`: parallel planes 10-40 cm "
              "above or below the first, one patch of at least `support_min_share` of the sampled points, "
              "hulls not overlapping): mOSD has one table per scene and no second support is found in any "
              "(the same labels with `max_tables` 1; without the 10 cm `support_min_step`, a catalogue past "
              "the table's visible edge in test60, 6 cm up, was taken as a second table, F1 unchanged); the "
              "tests `test_two_tables_at_different_heights_each_hold_their_box` and "
              "`test_further_supports_finds_a_table_beside_but_not_a_floor_under_or_a_wall` show the rest."]
    return lines


SPEED_TITLE = "## Segmentation speed in CPU and wall time (`auto`, mOSD learn and dev)"


def _mosd_frames(split: str, scenes: list[str]):
    """A loader of mOSD scenes ``scenes`` of ``split`` (learn, dev) as {name: Frame} without labels."""
    def load() -> dict:
        frames = {}
        for s in scenes:
            frame = read_pcd(DATA / "mosd" / split / f"{s}.pcd")
            frame.labels = None
            frames[s] = frame
        return frames
    return load


SPEED_ROWS: list[tuple[str, Callable[[], dict]]] = [
    ("learn", _mosd_frames("learn", LEARN_SCENES)),
    ("dev", _mosd_frames("dev", DEV_SCENES)),
]
"""The rows of the speed table: (name, a function giving {scene name: Frame}). Append a row to time
another set of frames (e.g. synthetic clutter) the same way; its digest is printed with the others."""


def speed_section() -> list[str]:
    """CPU and wall time of ``auto`` per frame and per stage for each row of ``SPEED_ROWS`` (one thread:
    OMP_NUM_THREADS=1 and OpenCV's pool set to 1, median of ``REPEATS`` runs after a warm-up; beside it,
    as extra columns, the least CPU time of the runs, the figure least disturbed by other jobs, and the
    system share of the CPU time with the page faults behind it), and a digest of every scene's point
    labels, so that a speed-up can be shown to leave the objects point for point unchanged."""
    import resource

    started = time.perf_counter()
    rows = [(name, load()) for name, load in SPEED_ROWS]
    load_before = os.getloadavg()[0]
    clock, threads = timing.CLOCK, cv2.getNumThreads()
    timing.CLOCK = time.process_time  # the stage times in CPU time too
    cv2.setNumThreads(1)
    cpu, wall, least, stages, digest, system = {}, {}, {}, {}, {}, {}
    try:
        segment(next(iter(rows[0][1].values())))  # warm-up
        for name, frames in rows:
            cpu[name], wall[name], least[name], stages[name], digest[name] = [], [], [], [], hashlib.sha256()
            before = resource.getrusage(resource.RUSAGE_SELF)
            for frame in frames.values():
                runs_cpu, runs_wall = [], []
                for _ in range(REPEATS):
                    t0, c0 = time.perf_counter(), time.process_time()
                    seg = segment(frame)
                    runs_cpu.append((time.process_time() - c0) * 1e3)
                    runs_wall.append((time.perf_counter() - t0) * 1e3)
                cpu[name].append(float(np.median(runs_cpu)))
                wall[name].append(float(np.median(runs_wall)))
                least[name].append(min(runs_cpu))
                stages[name].append(seg.ms)
                digest[name].update(seg.point_labels(len(frame)).tobytes())
            after, n_runs = resource.getrusage(resource.RUSAGE_SELF), REPEATS * len(frames)
            # Per run: system CPU ms (ru_stime ticks, and so coarse per run but not over many) and faults.
            system[name] = ((after.ru_stime - before.ru_stime) * 1e3 / n_runs,
                            (after.ru_minflt - before.ru_minflt) / n_runs)
    finally:
        timing.CLOCK = clock
        cv2.setNumThreads(threads)
    load_after = os.getloadavg()[0]
    lines = ["", SPEED_TITLE, "",
             "Time per 640x480 frame from the loaded frame to the object list, median of "
             f"{REPEATS} runs per scene after one warm-up, in one thread (OMP_NUM_THREADS=1, "
             "`cv2.setNumThreads(1)`, as PCL's reference run): CPU time (`time.process_time`) and wall "
             f"time (`time.perf_counter`). Load average {load_before:.1f} before, {load_after:.1f} after, "
             f"on {os.cpu_count()} cores: on a shared machine the wall time includes waiting for a core, "
             "and neither figure is free of the slower caches of a loaded machine. Extra columns: the median "
             f"and p90 over the scenes of each scene's least CPU time of its {REPEATS} runs (the figure least "
             "disturbed by other jobs; the targets are on the median columns), and the system CPU time and "
             "minor page faults per run (the kernel handing back freed memory: part of the CPU time, and "
             "much of its run-to-run spread).", "",
             "| scenes | CPU median ms | CPU p90 ms | CPU max ms | wall median ms | wall p90 ms | wall max ms "
             "| targets | least CPU median ms | least CPU p90 ms | system ms per run | page faults per run |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, _ in rows:
        (cmed, cp90), (wmed, wp90) = median_p90(cpu[name]), median_p90(wall[name])
        lmed, lp90 = median_p90(least[name])
        lines.append(f"| {name} ({len(cpu[name])}) | {cmed:.1f} | {cp90:.1f} | {max(cpu[name]):.1f} | "
                     f"{wmed:.1f} | {wp90:.1f} | {max(wall[name]):.1f} | median <= 30, p90 <= 60 | "
                     f"{lmed:.1f} | {lp90:.1f} | {system[name][0]:.1f} | {system[name][1]:.0f} |")
    lines += ["", "Median stage CPU times (ms; `project` and `unproject` only on the unorganised scenes, "
              "their medians over those):", ""]
    for name, _ in rows:
        keys = list(dict.fromkeys(k for st in stages[name] for k in st))
        parts = [f"{k} {np.median([st[k] for st in stages[name] if k in st]):.1f}" for k in keys]
        lines.append(f"- {name}: " + ", ".join(parts))
    lines += ["", "sha256 of the point labels of all scenes in order (objects point for point): "
              + ", ".join(f"{name} `{digest[name].hexdigest()[:16]}`" for name, _ in rows)
              + f". This section took {time.perf_counter() - started:.0f} s (`python bench/bench_segment.py "
              "--speed` re-measures it alone)."]
    return lines


def update_speed_section() -> None:
    """Re-measure only the speed section of bench/results/segment.md (``--speed``)."""
    need_shared()
    path = RESULTS / "segment.md"
    old = path.read_text() if path.exists() else ""
    head = old.split("\n## Segmentation speed")[0].split("\n_Measured ")[0].rstrip()
    markdown = head + "\n" + "\n".join(speed_section())
    print(markdown[len(head):])
    write_section("segment", markdown)


if __name__ == "__main__":
    if "--speed" in sys.argv[1:]:
        update_speed_section()
    else:
        main()
