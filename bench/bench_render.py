"""`kinrec render`: speed, geometric exactness, and recognition trained on renders only.

1. Speed: 640x480 views of the parametric mug on its turntable (with and without the Kinect model),
   and whole table scenes. Wall-clock views/s *and* CPU ms per view (the machine is shared).
2. Exactness: a 10 cm cube, no noise: back-projection error, mask IoU with the projected silhouette.
3. Recognition, synthetic only: train `vfh` on 40 noisy turntable views of each of the six built-in
   models (through kinrec train's own path: table-top segmentation of each view), then recognise 20
   noisy low-clutter scenes holding all six; identity F1 and pose recall (ADD-S < 10 % of the
   model diameter). Nothing here was tuned: every parameter is a default (renderer, noise, vfh).
4. Segmentation, synthetic high clutter (touching, stacked, occluding): `segment(..., "auto")`
   scored with bench/_segment_score.score_scene, the mOSD protocol (bench/_synthetic_segment.py, the
   same row bench_segment shows).

Run: .venv/bin/python bench/bench_render.py [--quick | --speed-only]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_section  # noqa: E402

from kinrec.frame import Intrinsics  # noqa: E402
from kinrec.geometry import rigid_inverse, transform_points  # noqa: E402
from kinrec.io import depth_to_points  # noqa: E402
from kinrec.render.models import PARAMETRIC_MODELS, parametric_model, turntable  # noqa: E402
from kinrec.render.noise import apply_kinect_noise  # noqa: E402
from kinrec.render.raycast import MeshScene, PlacedMesh  # noqa: E402
from kinrec.render.scenes import SceneConfig, render_scenes  # noqa: E402
from kinrec.render.views import default_render_jobs, render_views, ring_viewpoints  # noqa: E402

QUICK = "--quick" in sys.argv  # a smoke run: fewer views and scenes, nothing written
N_VIEWS = 12 if QUICK else 40
N_SCENES = 3 if QUICK else 20


# Scene camera ranges scored (docs/render.md, "Scenes"): the and its far half. (The first
# round's draw, SceneConfig(far_limit=inf), put objects up to ~1.9 m deep, past segment()'s
# z <= 1.5 m pass-through: F1 0.829 then, every miss but 4 an object cut by it.)
RANGES = {
    "spec": SceneConfig(),
    "far": SceneConfig(distance=(1.0, 1.5), near_limit=1.0),
}
RANGE_TITLES = {
    "spec": "every object point 0.5-1.5 m deep (the issue's range; camera 0.5-1.5 m from the objects' centre)",
    "far": "every object point 1.0-1.5 m deep (the far half of the range)",
}


def _timed(fn, n: int, passes: int = 3) -> tuple[float, float]:  # noqa: ANN001
    """(wall s, CPU s) per call of fn(i), i < n: the best of ``passes`` passes (the machine is shared)."""
    best = (np.inf, np.inf)
    for _ in range(passes):
        w0, c0 = time.perf_counter(), time.process_time()
        for i in range(n):
            fn(i)
        wall, cpu = (time.perf_counter() - w0) / n, (time.process_time() - c0) / n
        best = min(best, (wall, cpu))
    return best


def _cpu_with_children() -> float:
    """CPU seconds of this process and of its ended children (render_views' worker processes)."""
    import resource

    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + kids.ru_utime + kids.ru_stime


def _speed() -> tuple[list[str], dict]:
    import open3d as o3d

    mug = parametric_model("mug")
    scene = MeshScene([PlacedMesh(mug, np.eye(4)), PlacedMesh(turntable(), np.eye(4))])
    cams = ring_viewpoints(20, (30.0, 45.0, 60.0), 0.8, (0, 0, mug.height / 2))
    intr = Intrinsics()
    scene.render(cams[0].cam_pose, intr)  # BVH build, first-call costs
    k = o3d.core.Tensor(np.array([[intr.fx, 0, intr.cx + 0.5], [0, intr.fy, intr.cy + 0.5], [0, 0, 1.0]]))
    rays = [o3d.t.geometry.RaycastingScene.create_rays_pinhole(
        k, o3d.core.Tensor(rigid_inverse(c.cam_pose)), intr.width, intr.height) for c in cams]
    rows, out = [], {}

    def row(label: str, wall: float, cpu: float) -> None:
        out[label] = 1 / wall
        rows.append(f"| {label} | {1 / wall:.1f} | {wall * 1e3:.0f} | {cpu * 1e3:.0f} | {1 / cpu:.1f} |")

    cases = (
        ("Embree ray casting, all 640x480 rays (`cast_rays`; render casts only its window)",
         lambda i: scene._raycasting_scene().cast_rays(rays[i])),
        ("one view, exact (`MeshScene.render`)", lambda i: scene.render(cams[i].cam_pose, intr)),
        ("one view, Kinect noise", lambda i: apply_kinect_noise(
            *(lambda r: (r.depth, r.rgb, r.cos_incidence))(scene.render(cams[i].cam_pose, intr)),
            np.random.default_rng(i))),
    )
    for label, fn in cases:
        row(label, *_timed(fn, len(cams)))
    with tempfile.TemporaryDirectory() as tmp:
        for n, jobs in ((40, 1), (40, 0), (80, 0)):
            best = (np.inf, np.inf)
            for _ in range(2):
                w0, c0 = time.perf_counter(), _cpu_with_children()
                render_views(mug, tmp, views=n, jobs=jobs)
                best = min(best, ((time.perf_counter() - w0) / n, (_cpu_with_children() - c0) / n))
            what = ("1 process" if jobs == 1 else
                    f"{default_render_jobs()} processes (the default; the worker's start-up included)")
            row(f"**`kinrec render mug --views {n}`**: noise + PNG/JSON files (render_views), {what}", *best)
        # The command itself, as a user runs it: its own --json rate, and the whole command's time
        # (interpreter start-up and imports too), best of 2.
        kinrec = Path(sys.executable).with_name("kinrec")
        best_cmd = None
        for _ in range(2):
            w0, c0 = time.perf_counter(), _cpu_with_children()
            done = subprocess.run([str(kinrec), "render", "mug", "--out", tmp, "--json"], check=True,
                                  capture_output=True, text=True)
            wall, cpu = time.perf_counter() - w0, _cpu_with_children() - c0
            rate = json.loads(done.stdout.strip().splitlines()[-1])["views_per_second"]
            if best_cmd is None or rate > best_cmd[0]:
                best_cmd = (rate, wall, cpu)
        rate, wall, cpu = best_cmd
        out["command"] = rate
        rows.append(f"| **`kinrec render mug --out DIR --json`** (80 views, the defaults): the rate it prints; "
                    f"the whole command took {wall:.1f} s wall, {cpu:.1f} s CPU with start-up "
                    f"({80 / wall:.1f} views/s) | {rate:.1f} | {1e3 / rate:.0f} | {cpu / 80 * 1e3:.0f} | "
                    f"{80 / cpu:.1f} |")
        meshes = [parametric_model(n) for n in PARAMETRIC_MODELS]
        w0, c0 = time.perf_counter(), time.process_time()
        render_scenes(meshes, tmp, count=3)
        row("table scene of 6 objects + ground truth + files (render_scenes)",
            (time.perf_counter() - w0) / 3, (time.process_time() - c0) / 3)
    return rows, out


def _cube() -> tuple[float, float]:
    from matplotlib.path import Path as MplPath
    from scipy.spatial import ConvexHull

    from kinrec.render.mesh import MeshModel
    from kinrec.render.models import grid_box

    side = 0.1
    v, t, c = grid_box((side, side, side), lambda f, s, tt: np.full((len(s), 3), 0.5), step=0.05)
    cube = MeshModel("cube", v, t, c)
    errs, ious = [], []
    rng = np.random.default_rng(0)
    intr = Intrinsics()
    vv, uu = np.mgrid[0:intr.height, 0:intr.width]
    pix = np.stack([uu.ravel(), vv.ravel()], 1)
    for _ in range(10):
        import cv2

        pose = np.eye(4)
        pose[:3, :3] = cv2.Rodrigues(rng.uniform(-np.pi, np.pi, 3))[0]
        pose[:3, 3] = [*rng.uniform(-0.1, 0.1, 2), rng.uniform(0.6, 1.4)]
        r = MeshScene([PlacedMesh(cube, pose)]).render(np.eye(4), intr)
        p = depth_to_points(np.where(r.depth > 0, r.depth, np.nan), intr)
        p = p[np.isfinite(p[:, 2])]
        q = np.abs(transform_points(rigid_inverse(pose), p).astype(np.float64) - [0, 0, side / 2])
        errs.append(np.abs(q.max(axis=1) - side / 2).mean())
        corners = np.array([[x, y, z] for x in (-side / 2, side / 2) for y in (-side / 2, side / 2) for z in (0, side)])
        uv = intr.project(transform_points(pose, corners))
        sil = MplPath(uv[ConvexHull(uv).vertices]).contains_points(pix).reshape(vv.shape)
        mask = r.instance > 0
        ious.append((mask & sil).sum() / (mask | sil).sum())
    return float(np.mean(errs)), float(np.min(ious))


def _recognition(tmp: Path) -> dict:
    from kinrec.evaluate.pose_error import diameter
    from kinrec.recognize.training import build_models, describe_jobs, jobs_from_folders

    meshes = {n: parametric_model(n) for n in PARAMETRIC_MODELS}
    t0 = time.perf_counter()
    for i, m in enumerate(meshes.values()):
        render_views(m, tmp / "views", views=N_VIEWS, seed=100 + i)
    t_render = time.perf_counter() - t0
    jobs, _ = jobs_from_folders(tmp / "views")
    trained = describe_jobs(jobs, n_jobs=2)  # each view's object pose comes from its _pose.json
    models = build_models(trained.records)
    per_object = {n: int((models.names == n).sum()) for n in meshes}
    out = {}
    for key, config in RANGES.items():
        folder = tmp / f"scenes_{key}"
        gt = json.loads(render_scenes(list(meshes.values()), folder, count=N_SCENES, clutter="low", seed=1,
                                      config=config).read_text())
        out[key] = _score(models, meshes, gt, folder)
        print(f"[{key}] F1 {out[key]['f1']:.3f}, pose recall {out[key]['pose_recall_tp']:.3f} of named, "
              f"{out[key]['pose_recall_all']:.3f} of all; missed {out[key]['missed']}", flush=True)
    out["views"], out["skipped"], out["render_s"] = per_object, len(trained.skipped), t_render
    out["diameters"] = {n: diameter(m.vertices) for n, m in meshes.items()}
    return out


def _score(models, meshes: dict, gt: dict, folder: Path) -> dict:  # noqa: ANN001 - ModelViews
    """`kinrec evaluate`'s own scoring (evaluate_dataset + summarize: IoU >= 0.5 matching, identity,
    pose recall from kinrec.evaluate.pose) of the scenes in ``folder``, plus the bench's tables."""
    from kinrec.evaluate.report import summarize
    from kinrec.evaluate.runner import EvalOptions, evaluate_dataset

    report = summarize(evaluate_dataset(folder, models=models, options=EvalOptions(method="vfh", n_jobs=2)))
    idn, pr = report["identity"], report["pose_recall"] or {"recall": 0.0, "recall_of_known_gt": 0.0,
                                                             "per_class": {}}
    truths, dets = report["ground_truth"], report["detections"]
    by_name = {n: [sum(t["correct"] for t in truths if t["name"] == n),
                   pr["per_class"].get(n, {}).get("correct", 0),
                   sum(t["name"] == n for t in truths), pr["per_class"].get(n, {}).get("diameter_m")]
               for n in meshes}  # named right, pose right, present, diameter from the model views
    by_visibility = {v: [sum(t["correct"] for t in truths if t["visibility"] == v),
                         sum(t["visibility"] == v for t in truths)] for v in ("full", "partial", "heavy")}
    wrong = [f"{d['scene']}: {d['predicted']} on {d['truth'] or 'no object'}" for d in dets
             if d["predicted"] != "unknown" and not d["correct"]]
    fnb = idn["fn_breakdown"]
    depth_lo, depth_hi, beyond = np.inf, 0.0, 0  # object points' depth range; objects reaching past 1.5 m
    for scene in gt["scenes"].values():
        for o in scene["objects"]:  # the model's depth span from its ground-truth pose (the pixels' depth is noisy)
            z = transform_points(np.asarray(o["pose"]), meshes[o["name"]].vertices)[:, 2]
            depth_lo, depth_hi = min(depth_lo, float(z.min())), max(depth_hi, float(z.max()))
            beyond += bool(z.max() > 1.5)
    return {"f1": report["summary"]["f1"], "tp": idn["tp"], "fp": idn["fp"], "fn": idn["fn"],
            "pose_recall_tp": pr["recall"], "pose_recall_all": pr["recall_of_known_gt"], "by_name": by_name,
            "wrong": wrong[:8], "by_visibility": by_visibility, "depth": (depth_lo, depth_hi), "beyond": beyond,
            "n_objects": len(truths), "missed": {"not segmented": fnb["not_segmented"],
                                                 "called unknown": fnb["reported_unknown"],
                                                 "wrong name": fnb["wrong_name"]}}


def _segmentation() -> dict:
    from _synthetic_segment import synthetic_segmentation

    r = synthetic_segmentation(N_SCENES)
    c = r.counts
    return {"f1": c.f1, "precision": c.precision, "recall": c.recall, "mean_iou": c.mean_iou, "n_gt": c.n_gt,
            "under": c.under, "over": c.over, "median_ms": r.median_ms}


def _recognition_lines(recog: dict, names: list[str]) -> list[str]:
    lines = []
    for key, what in RANGE_TITLES.items():
        r = recog[key]
        miss = ", ".join(f"{k} {v}" for k, v in r["missed"].items())
        lines += [
            f"**{what}**: `vfh` identity F1 **{r['f1']:.4f}** (TP {r['tp']}, FP {r['fp']}, FN {r['fn']}: {miss}); "
            f"pose recall (ADD-S < 0.1 d) **{r['pose_recall_tp']:.3f}** of correctly named objects, "
            f"{r['pose_recall_all']:.3f} of all objects present. Model points' depth (ground-truth poses) "
            f"{r['depth'][0]:.3f}-{r['depth'][1]:.3f} m; {r['beyond']} of {r['n_objects']} objects reach past 1.5 m.",
            "",
            "| object | mesh diameter (m) | diameter from the model views (m) | named right / present | pose right |",
            "|---|---|---|---|---|",
            *[f"| {n} | {recog['diameters'][n]:.3f} | "
              + ("-" if r['by_name'][n][3] is None else f"{r['by_name'][n][3]:.3f}")
              + f" | {r['by_name'][n][0]} / {r['by_name'][n][2]} | {r['by_name'][n][1]} |" for n in names],
            "",
            "Named right / present by visibility (share of the object's unoccluded pixels seen: full >= 90 %, "
            "partial >= 50 %, heavy < 50 %): "
            + ", ".join(f"{v} {a} / {b}" for v, (a, b) in r["by_visibility"].items()) + ".",
            "",
            ("Wrong names (first few): " + "; ".join(r["wrong"])) if r["wrong"] else "No wrong names.",
            "",
        ]
    return lines


def _speed_lines() -> list[str]:
    load_before = os.getloadavg()
    w0, c0 = time.perf_counter(), time.process_time()
    speed_rows, _ = _speed()
    took = (time.perf_counter() - w0, time.process_time() - c0)
    load_after = os.getloadavg()
    return [
        "Open3D CPU ray casting (`RaycastingScene`), 640x480, Kinect v1 intrinsics; the mug on its turntable",
        "(20 views, best of 3 passes; render_views: 40 and 80 views (80 is `kinrec render`'s default), best of",
        "2, each call starting its worker process afresh). Wall-clock figures depend on what else runs: load",
        f"average (1 / 5 min) {load_before[0]:.1f} / {load_before[1]:.1f} before, "
        f"{load_after[0]:.1f} / {load_after[1]:.1f} after, on {os.cpu_count()} cores. CPU ms counts",
        "every thread of the process and of its worker processes (Embree uses every core in the first three",
        "rows), so views per CPU-second is the rate of one idle core doing all the work. With several",
        "processes the views are shared through one pipe of view numbers: this process renders while the",
        "worker starts (~0.5-1 s). The target (issue 13) is >= 20 views/s wall for `kinrec render`.",
        f"This section took {took[0]:.0f} s wall, {took[1]:.0f} s CPU.",
        "",
        "| what | views/s (wall) | ms/view (wall) | CPU ms/view | views per CPU-second |",
        "|---|---|---|---|---|",
        *speed_rows,
    ]


SPEED_START, SPEED_END = "Open3D CPU ray casting", "Exactness, "


def _respeed() -> None:
    """``--speed-only``: re-measure the speed table in the stored results, keep the rest as measured."""
    from _common import RESULTS

    path = RESULTS / "render.md"
    text = path.read_text()
    i0, i1 = text.index(SPEED_START), text.index(SPEED_END)
    lines = _speed_lines()
    print("\n".join(lines))
    path.write_text(text[:i0] + "\n".join(lines) + "\n\n" + text[i1:])


def main() -> None:
    if "--speed-only" in sys.argv:
        _respeed()
        return
    speed_lines = _speed_lines()
    print("\n".join(speed_lines), flush=True)
    cube_err, cube_iou = _cube()
    with tempfile.TemporaryDirectory() as tmp:
        recog = _recognition(Path(tmp))
    seg = _segmentation()
    names = list(PARAMETRIC_MODELS)
    lines = [
        "## Rendering (`kinrec render`, synthetic)",
        "",
        *speed_lines,
        "",
        f"Exactness, 10 random poses of a 10 cm cube at 0.6-1.4 m, no noise: mean back-projection error "
        f"{cube_err * 1e3:.4f} mm; worst mask IoU with the projected silhouette {cube_iou:.4f}.",
        "",
        "### Recognition trained on renders only (synthetic; nothing tuned, all defaults)",
        "",
        f"Training: {N_VIEWS} Kinect-noise turntable views (elevations 30/45/60 degrees, 0.8 m) of each built-in",
        "model, read through `kinrec train`'s own path (table-top segmentation of each view): "
        + ", ".join(f"{n} {recog['views'][n]}" for n in names) + f" views described ({recog['skipped']} skipped).",
        f"Test: {N_SCENES} low-clutter noisy scenes, all six objects each, cameras 20-50 degrees down (two ranges):",
        "scored by `kinrec evaluate`'s own code (`evaluate_dataset` with the trained models, `vfh` defaults:",
        "point IoU >= 0.5 one to one, identity F1; pose recall from `kinrec.evaluate.pose`: estimated model",
        "pose = detection pose x the matched training view's object pose, ADD-S < 10 % of the diameter of",
        "the model views' union of points in the object frame; the mesh's diameter is shown beside it).",
        "",
        *_recognition_lines(recog, names),
        "### Segmentation, synthetic high clutter (touching, stacked, occluding)",
        "",
        f"{N_SCENES} scenes of the six built-in models, Kinect noise, `segment()` defaults (auto), the mOSD",
        "protocol (bench/_segment_score.py): "
        f"F1 {seg['f1']:.3f}, precision {seg['precision']:.3f}, recall {seg['recall']:.3f}, "
        f"mean best IoU {seg['mean_iou']:.3f} over {seg['n_gt']} objects ({seg['under']} under-, {seg['over']} "
        f"over-segmented; median {seg['median_ms']:.0f} ms per scene). The same row goes under bench_segment's "
        "dev table (bench/_synthetic_segment.py).",
    ]
    text = "\n".join(lines)
    print(text)
    if not QUICK:
        write_section("render", text)


if __name__ == "__main__":
    main()
