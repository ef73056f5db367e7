"""The synthetic row of the segmentation bench: 20 rendered high-clutter table scenes (issue 13).

``kinrec render scene --clutter high`` of the six built-in models (touching, stacked, partly
occluding each other, flat objects under others), Kinect noise, cameras 0.5-1.5 m away looking down
20-50 degrees; scored like mOSD (``_segment_score.score_scene``: pixel IoU >= 0.5 over the valid
pixels, one to one). Nothing here was tuned on these scenes: ``segment()``'s defaults.

bench_segment.py adds the row under its dev table (``synthetic_segment_line``); bench_render.py
prints the same figures in its own results.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _segment_score import Counts, score_scene  # noqa: E402

from kinrec.io.pcd import read_pcd  # noqa: E402
from kinrec.render.models import PARAMETRIC_MODELS, parametric_model  # noqa: E402
from kinrec.render.scenes import render_scenes  # noqa: E402

N_SCENES = 20
SEED = 2  # the scene draw (bench_render's from the first round; never changed to suit a figure)


@dataclass
class SyntheticSegmentation:
    """The synthetic set's scores: counts over every scene, the median and p90 wall ms of ``segment()``."""

    counts: Counts
    median_ms: float
    p90_ms: float
    n_scenes: int


def synthetic_segment_scenes(out: str | Path, count: int = N_SCENES, seed: int = SEED, clutter: str = "high"
                             ) -> tuple[Path, dict]:
    """Render the synthetic segmentation set (all six built-in models, Kinect noise) into ``out``.

    Returns (folder, ground truth dict); each ``<folder>/scene_NNN.pcd`` carries the mOSD label field.
    """
    meshes = [parametric_model(n) for n in PARAMETRIC_MODELS]
    gt_path = render_scenes(meshes, out, count=count, clutter=clutter, seed=seed)
    return Path(out), json.loads(gt_path.read_text())


def synthetic_segmentation(count: int = N_SCENES, method: str = "auto", config: object | None = None
                           ) -> SyntheticSegmentation:
    """Render the set into a temporary folder, segment every scene (``segment(frame, method, config)``,
    one warm-up call first) and score it."""
    from kinrec.segment import segment

    total, ms = Counts(), []
    with tempfile.TemporaryDirectory() as tmp:
        folder, gt = synthetic_segment_scenes(Path(tmp) / "synthetic_high", count)
        stems = sorted(gt["scenes"])
        frames = {s: read_pcd(folder / f"{s}.pcd") for s in stems}
        segment(frames[stems[0]], method, config)  # warm-up
        for s in stems:
            frame = frames[s]
            t0 = time.perf_counter()
            seg = segment(frame, method, config)
            ms.append((time.perf_counter() - t0) * 1e3)
            total += score_scene(seg.point_labels(len(frame)), frame.labels,
                                 [o["mask_labels"] for o in gt["scenes"][s]["objects"]])
    return SyntheticSegmentation(total, float(np.median(ms)), float(np.percentile(ms, 90)), len(stems))


def synthetic_segment_line(method: str = "auto") -> str:
    """One row of bench_segment's dev table (its columns: method, F1, precision, recall, mixed,
    complex, under, over, median ms, p90 ms, unorganised scenes read as), clearly synthetic."""
    r = synthetic_segmentation(method=method)
    c = r.counts
    return (f"| **synthetic** (`kinrec render scene --clutter high`, {r.n_scenes} scenes, {c.n_gt} objects, "
            f"not mOSD): kinrec `{method}` | {c.f1:.3f} | {c.precision:.3f} | {c.recall:.3f} | – | – | "
            f"{c.under} | {c.over} | {r.median_ms:.1f} | {r.p90_ms:.1f} | (organised) |")


if __name__ == "__main__":
    print(synthetic_segment_line())
