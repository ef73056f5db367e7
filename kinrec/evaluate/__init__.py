"""Evaluation against ground truth: annotated scenes and view datasets, splits, matching, the papers'
metrics and report files (``kinrec evaluate``).

    from kinrec.evaluate import EvalOptions, evaluate_dataset, parse_split, write_report
    run = evaluate_dataset("data/mosd/learn", options=EvalOptions(split=parse_split("loso")))
    report = write_report(run, "out/")          # report.json, report.md, PNG plots
    print(report["summary"]["f1"])

Modules: ``groundtruth`` (file format, ``gt_objects``), ``matching`` (detection <-> object),
``splits`` (datasets and folds), ``metrics`` (pure functions), ``scoring`` (per-detection records),
``runner`` (train/test orchestration), ``report`` and ``plots`` (files).
"""

from __future__ import annotations

import importlib
from typing import Any

# Lazy exports: ``import kinrec.evaluate.groundtruth`` (used by training) stays light.
_EXPORTS = {
    "GroundTruth": "groundtruth", "GTObject": "groundtruth", "ObjectAnnotation": "groundtruth",
    "SceneGroundTruth": "groundtruth", "find_groundtruth": "groundtruth", "gt_objects": "groundtruth",
    "load_groundtruth": "groundtruth", "table_plane": "groundtruth",
    "MatchCriteria": "matching", "Matching": "matching", "match_regions": "matching",
    "summarize": "report", "write_report": "report",
    "EvalOptions": "runner", "EvaluationRun": "runner", "evaluate_dataset": "runner",
    "Split": "splits", "parse_split": "splits",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"kinrec.evaluate.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'kinrec.evaluate' has no attribute {name!r}")
