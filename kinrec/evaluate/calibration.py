"""Is ``confidence`` a probability? The reliability diagram and the expected calibration error.

Detections are put in ``n_bins`` equal-width confidence bins; in each, the mean confidence is set
against the share of detections whose best candidate names the object rightly. The expected
calibration error (ECE; Naeini, Cooper & Hauskrecht, "Obtaining well calibrated probabilities using
Bayesian binning", AAAI 2015; Guo et al., "On calibration of modern neural networks", ICML 2017) is

    ECE = sum_b (n_b / n) |accuracy_b - confidence_b|

and the maximum calibration error (MCE) the largest of those gaps over non-empty bins.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["DEFAULT_BINS", "plot_reliability", "reliability"]

DEFAULT_BINS = 10
"""Guo et al.'s ten bins (0.1 wide)."""


def reliability(confidence: Sequence[float], correct: Sequence[bool], n_bins: int = DEFAULT_BINS
                ) -> dict[str, Any]:
    """The reliability table and ECE / MCE of confidences against outcomes.

    Args:
        confidence: (N,) float in [0, 1] (values outside are clipped).
        correct: (N,) bool, the event the confidence claims (best candidate is the right name).
        n_bins: equal-width bins over [0, 1]; the last bin includes 1.

    Returns:
        ``{"edges": (B + 1,), "count": (B,) int, "confidence": (B,) mean confidence (NaN if empty),
        "accuracy": (B,) share correct (NaN if empty), "ece": float, "mce": float, "n": int}``,
        lists for JSON; ece and mce NaN when N = 0.
    """
    c = np.clip(np.asarray(confidence, dtype=np.float64), 0.0, 1.0)
    y = np.asarray(correct, dtype=bool)
    if c.shape != y.shape:
        raise ValueError(f"{c.shape[0]} confidences but {y.shape[0]} outcomes")
    edges = np.linspace(0.0, 1.0, n_bins + 1)
    which = np.clip(np.searchsorted(edges, c, side="right") - 1, 0, n_bins - 1)
    count = np.bincount(which, minlength=n_bins)
    conf_sum = np.bincount(which, weights=c, minlength=n_bins)
    hit_sum = np.bincount(which, weights=y.astype(np.float64), minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_conf = conf_sum / count
        acc = hit_sum / count
    gap = np.abs(acc - mean_conf)
    n = int(len(c))
    full = count > 0
    ece = float((count[full] / n * gap[full]).sum()) if n else float("nan")
    mce = float(gap[full].max()) if n else float("nan")
    return {"edges": edges.tolist(), "count": count.astype(int).tolist(), "confidence": mean_conf.tolist(),
            "accuracy": acc.tolist(), "ece": ece, "mce": mce, "n": n}


def plot_reliability(report: dict[str, Any], path: Path) -> Path:
    """``reliability.png``: accuracy against confidence per bin (bars), the diagonal of perfect
    calibration, and the detections per bin; the title gives ECE and MCE."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cal = report["calibration"]
    edges = np.asarray(cal["edges"], dtype=float)
    acc = np.array([np.nan if a is None else a for a in cal["accuracy"]], dtype=float)
    conf = np.array([np.nan if a is None else a for a in cal["confidence"]], dtype=float)
    count = np.asarray(cal["count"], dtype=float)
    width = np.diff(edges)
    fig, (ax, axn) = plt.subplots(2, 1, figsize=(5, 6), gridspec_kw={"height_ratios": [3, 1]}, sharex=True)
    ax.bar(edges[:-1], np.nan_to_num(acc), width=width, align="edge", color="C0", alpha=0.8,
           edgecolor="k", lw=0.5, label="share right (per bin)")
    ax.plot(conf, acc, "o", color="C3", ms=4, label="(mean confidence, share right)")
    ax.plot([0, 1], [0, 1], color="0.4", ls="--", lw=1, label="perfectly calibrated")
    ece = cal["ece"]
    mce = cal["mce"]
    ax.set(xlim=(0, 1), ylim=(0, 1.02), ylabel="share of detections rightly named",
           title=f"Reliability: {Path(report['dataset']).name}, {report['method']}, "
                 f"{report['split'] or 'database'}\nECE {ece:.3f}, MCE {mce:.3f} (n = {cal['n']})"
           if ece is not None and mce is not None else "Reliability: no detections")
    ax.title.set_fontsize(9)
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)
    axn.bar(edges[:-1], count, width=width, align="edge", color="0.6", edgecolor="k", lw=0.5)
    axn.set(xlabel="confidence", ylabel="detections")
    axn.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
