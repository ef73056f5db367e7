"""`kinrec evaluate` end to end on the two acceptance datasets, with PCL 1.13's figures beside ours:

- ../shared/data/vfh_views, --split even-odd (closed set; reference: anchor_views_8.json closed_pcl);
- ../shared/data/mosd/learn, --split leave-one-scene-out (reference: anchor_scenes_learn_loso.json,
  closed set), reports and plots included in the wall time.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import DATA, REFERENCE, need_shared, write_section  # noqa: E402

from kinrec.evaluate.report import format_figure as _f  # noqa: E402
from kinrec.evaluate.report import write_report  # noqa: E402
from kinrec.evaluate.runner import EvalOptions, evaluate_dataset  # noqa: E402
from kinrec.evaluate.splits import parse_split  # noqa: E402


def run(dataset: Path, split: str, out: Path, unknown: tuple[str, ...] = (), n_jobs: int = 2,
        method: str = "vfh") -> tuple[dict, float]:
    t0 = time.perf_counter()
    options = EvalOptions(method=method, split=parse_split(split), unknown=frozenset(unknown), n_jobs=n_jobs)
    result = evaluate_dataset(dataset, options=options)
    report = write_report(result, out)
    return report, time.perf_counter() - t0


def main() -> None:
    need_shared()
    ref_views_all = json.loads((REFERENCE / "anchor_views_8.json").read_text())
    ref_views, ref_unknown = ref_views_all["closed_pcl"], ref_views_all["unknown_pcl"]
    held = tuple(ref_views_all["held_out_for_unknown"])
    ref_loso = json.loads((REFERENCE / "anchor_scenes_learn_loso.json").read_text())
    ref_scenes = ref_loso["closed"]
    with tempfile.TemporaryDirectory() as tmp:
        views, t_views = run(DATA / "vfh_views", "even-odd", Path(tmp) / "views")
        vunk, _ = run(DATA / "vfh_views", "even-odd", Path(tmp) / "views_unknown", held)
        scenes, t_scenes = run(DATA / "mosd" / "learn", "leave-one-scene-out", Path(tmp) / "scenes")
        fh, _ = run(DATA / "mosd" / "learn", "leave-one-scene-out", Path(tmp) / "scenes_fh", method="fpfh-hue")
    sv, ss = views["summary"], scenes["summary"]
    idn, ref_idn = scenes["identity"], ref_scenes["identity"]
    fidn = fh["identity"]
    lines = [
        "## evaluate", "",
        "`kinrec evaluate` end to end (train per fold in memory, recognise, score, write report.json, "
        "report.md and 5 plots), default `vfh` method, 2 worker processes.", "",
        f"**vfh_views, even-odd** ({sv['n_frames']} test views, {views['n_train_views']['mean']:.0f} "
        f"training views): wall {t_views:.1f} s, {_f(sv['ms_per_frame'], 0)} ms per test view.", "",
        "| | accuracy | precision | recall | F1 | AUC | AP |",
        "|---|---|---|---|---|---|---|",
        f"| kinrec | {_f(sv['accuracy'])} | {_f(sv['precision'])} | {_f(sv['recall'])} | {_f(sv['f1'])} | "
        f"{_f(sv['auc'])} | {_f(sv['ap'])} |",
        f"| PCL 1.13 (kNN / after ICP) | {ref_views['knn']['accuracy']:.3f} / "
        f"{ref_views['icp']['accuracy']:.3f} | | | | | |", "",
        f"With {', '.join(held)} held out as unknown ({vunk['summary']['n_known_gt']} known, "
        f"{vunk['unknown']['n_unknown_gt']} unknown test views): known-vs-unknown AUC by confidence "
        f"{_f(vunk['summary']['auc_known'])}, by descriptor distance {_f(vunk['summary']['auc_known_distance'])} "
        f"(PCL, by distance: {ref_unknown['auc']:.3f}); known views named right "
        f"{_f(vunk['summary']['recall'])} (PCL, ICP, no threshold: "
        f"{ref_unknown['known_accuracy_icp_no_threshold']:.3f}); unknown views rejected "
        f"{_f(vunk['unknown']['true_rejection_rate'])}.", "",
        f"**mOSD learn, leave one scene out** ({ss['n_frames']} scenes, {ss['n_known_gt']} known objects): "
        f"wall {t_scenes:.1f} s including training 45 folds and the plots; "
        f"{_f(ss['ms_per_frame'], 0)} ms per scene (median {_f(ss['ms_per_frame_median'], 0)}; PCL median "
        f"{ref_loso['ms_per_scene']['total']['median']:.0f}).",
        "",
        "| | TP | FP | FN | precision | recall | F1 | macro F1 | seg. F1 | accuracy given seg. |",
        "|---|---|---|---|---|---|---|---|---|---|",
        f"| kinrec `vfh` | {idn['tp']} | {idn['fp']} | {idn['fn']} | {_f(idn['precision'])} | "
        f"{_f(idn['recall'])} | {_f(idn['f1'])} | {_f(idn['macro_f1'])} | "
        f"{_f(scenes['segmentation']['f1'])} | "
        f"{_f(scenes['accuracy_given_segmentation']['accuracy'])} |",
        f"| kinrec `fpfh-hue` | {fidn['tp']} | {fidn['fp']} | {fidn['fn']} | {_f(fidn['precision'])} | "
        f"{_f(fidn['recall'])} | {_f(fidn['f1'])} | {_f(fidn['macro_f1'])} | "
        f"{_f(fh['segmentation']['f1'])} | {_f(fh['accuracy_given_segmentation']['accuracy'])} |",
        f"| PCL 1.13 (closed set) | {ref_idn['tp']} | {ref_idn['fp']} | {ref_idn['fn']} | "
        f"{ref_idn['precision']:.3f} | {ref_idn['recall']:.3f} | {ref_idn['f1']:.3f} | "
        f"{ref_idn['macro_f1']:.3f} | {ref_scenes['segmentation']['f1']:.3f} | "
        f"{ref_scenes['accuracy_given_segmentation']['accuracy']:.3f} |", "",
        f"Scenes: AUC {_f(ss['auc'])}, AP {_f(ss['ap'])}; best F1 over a descriptor-distance threshold "
        f"{_f(scenes['descriptor_distance']['best_f1_threshold']['f1'])} "
        f"(PCL open set: {ref_loso['open']['identity']['f1']:.3f}).",
    ]
    text = "\n".join(lines)
    print(text)
    write_section("evaluate", text)


if __name__ == "__main__":
    main()
