"""PNG plots of an evaluation report (matplotlib, Agg backend): ROC, precision-recall, confusion
matrix, distance-bin bars and the timing breakdown. Each takes the ``summarize`` dict."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only, never a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from kinrec.evaluate.calibration import plot_reliability  # noqa: E402

DPI = 110


def _arr(values: list | None) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in (values or [])], dtype=float)


def _legend(ax: plt.Axes, loc: str) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc=loc, fontsize=8)


def _title(report: dict[str, Any], what: str) -> str:
    return f"{what}: {Path(report['dataset']).name}, {report['method']}, {report['split'] or 'database'}"


def plot_roc(report: dict[str, Any], path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(5, 5))
    roc = report["roc"]
    fpr, tpr = _arr(roc["fpr"]), _arr(roc["tpr"])
    if len(fpr) and np.isfinite(fpr).all() and np.isfinite(tpr).all():
        ax.plot(fpr, tpr, lw=2, label=f"correct name vs confidence (AUC {roc['auc']:.3f})")
        op = roc["operating_point"]
        if op["tpr"] is not None and op["tnr"] is not None:
            ax.plot([1 - op["tnr"]], [op["tpr"]], "o", ms=8, color="C3",
                    label=f"operating point (TPR {op['tpr']:.2f}, TNR {op['tnr']:.2f})")
    else:
        ax.text(0.5, 0.5, "undefined: needs correct and wrong detections", ha="center", va="center")
    rk = report.get("roc_known")
    if rk:
        ax.plot(_arr(rk["fpr"]), _arr(rk["tpr"]), lw=1.5, ls="--",
                label=f"known vs unknown by distance (AUC {rk['auc']:.3f})")
    ax.plot([0, 1], [0, 1], color="0.7", lw=1, ls=":")
    ax.set(xlim=(0, 1), ylim=(0, 1.02), xlabel="false positive rate", ylabel="true positive rate",
           title=_title(report, "ROC"))
    ax.title.set_fontsize(9)
    _legend(ax, "lower right")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_pr(report: dict[str, Any], path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(5, 5))
    pr = report["pr"]
    p, r = _arr(pr["precision"]), _arr(pr["recall"])
    if len(p) and np.isfinite(r).all():
        ax.step(np.r_[0, r], np.r_[p[0], p], where="pre", lw=2, label=f"AP {pr['ap']:.3f}")
        s = report["summary"]
        if s["precision"] is not None and s["recall"] is not None:
            ax.plot([s["recall"]], [s["precision"]], "o", ms=8, color="C3",
                    label=f"operating point (P {s['precision']:.2f}, R {s['recall']:.2f})")
    else:
        ax.text(0.5, 0.5, "undefined: no known object", ha="center", va="center")
    ax.set(xlim=(0, 1), ylim=(0, 1.02), xlabel="recall (known objects)", ylabel="precision",
           title=_title(report, "Precision-recall"))
    ax.title.set_fontsize(9)
    _legend(ax, "lower left")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_confusion(report: dict[str, Any], path: Path) -> Path:
    conf = report["confusion"]
    m = np.asarray(conf["matrix"], dtype=float)
    rows, cols = conf["rows"], conf["cols"]
    size = max(5.0, 0.42 * max(len(rows), len(cols)) + 2.5)
    fig, ax = plt.subplots(figsize=(size + 1, size))
    norm = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
    im = ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    if m.size <= 900:
        for i in range(m.shape[0]):
            for j in range(m.shape[1]):
                if m[i, j]:
                    ax.text(j, i, int(m[i, j]), ha="center", va="center", fontsize=7,
                            color="white" if norm[i, j] > 0.6 else "black")
    ax.set_xticks(range(len(cols)), cols, rotation=70, ha="right", fontsize=7)
    ax.set_yticks(range(len(rows)), rows, fontsize=7)
    ax.set(xlabel="predicted", ylabel="truth", title=_title(report, "Confusion (row-normalised)"))
    ax.title.set_fontsize(9)
    fig.colorbar(im, ax=ax, fraction=0.04)
    return _save(fig, path)


def plot_distance_bins(report: dict[str, Any], path: Path) -> Path:
    bins = [b for b in report["distance_bins"]]
    fig, ax = plt.subplots(figsize=(6, 4))
    x = np.arange(len(bins))
    width = 0.27
    for k, (key, label) in enumerate((("precision", "precision"), ("recall", "recall"), ("f1", "F1"))):
        vals = _arr([b[key] for b in bins])
        bars = ax.bar(x + (k - 1) * width, np.nan_to_num(vals), width, label=label)
        for bar, v in zip(bars, vals):
            if np.isfinite(v):
                ax.text(bar.get_x() + bar.get_width() / 2, v + 0.01, f"{v:.2f}", ha="center", fontsize=7)
    ax.set_xticks(x, [f"{b['bin']} m\n({b['n_known_gt']} known GT)" for b in bins], fontsize=8)
    ax.set(ylim=(0, 1.1), ylabel="score", title=_title(report, "By object distance"))
    ax.title.set_fontsize(9)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


def plot_timing(report: dict[str, Any], path: Path) -> Path:
    timing = {k: v for k, v in report["timing_ms"].items() if k not in ("total",) and v["n"]}
    fig, ax = plt.subplots(figsize=(6, 0.45 * max(len(timing), 3) + 1.5))
    names = list(timing)
    means = _arr([timing[k]["mean"] for k in names])
    stds = _arr([timing[k]["std"] for k in names])
    y = np.arange(len(names))
    ax.barh(y, means, xerr=stds, color="C0", alpha=0.85, capsize=3)
    for yi, m, sd in zip(y, means, np.nan_to_num(stds)):
        ax.text(m + sd, yi, f"  {m:.1f}", va="center", fontsize=8)
    ax.set_yticks(y, [("train (per view)" if k == "train_view" else k) for k in names], fontsize=8)
    ax.set_xlim(0, float(np.nanmax(means + np.nan_to_num(stds))) * 1.18 if len(means) else 1)
    ax.invert_yaxis()
    total = report["timing_ms"].get("total")
    sub = f"; total {total['mean']:.0f} ± {total['std']:.0f} ms/frame ({total['fps']:.2f} fps)" if total and \
        total["mean"] is not None else ""
    ax.set(xlabel="ms (mean ± std)", title=_title(report, "Timing per stage") + sub)
    ax.title.set_fontsize(8)
    ax.grid(axis="x", alpha=0.3)
    return _save(fig, path)


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def write_plots(report: dict[str, Any], out_dir: Path) -> list[Path]:
    """All plots into ``out_dir``: roc.png, pr.png, confusion.png, distance_bins.png, timing.png,
    reliability.png."""
    out_dir = Path(out_dir)
    return [plot_roc(report, out_dir / "roc.png"), plot_pr(report, out_dir / "pr.png"),
            plot_confusion(report, out_dir / "confusion.png"),
            plot_distance_bins(report, out_dir / "distance_bins.png"),
            plot_timing(report, out_dir / "timing.png"),
            *([plot_reliability(report, out_dir / "reliability.png")] if report.get("calibration") else [])]
