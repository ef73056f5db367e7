"""Evaluation against ground truth: annotated scenes and view datasets, splits, matching, the papers'
metrics and report files (``kinrec evaluate``).

    from kinrec.evaluate import EvalOptions, evaluate_dataset, parse_split, write_report
    run = evaluate_dataset("data/mosd/learn", options=EvalOptions(split=parse_split("loso")))
    report = write_report(run, "out/")          # report.json, report.md, PNG plots
    print(report["summary"]["f1"])

The ground-truth file format is ``kinrec.io.groundtruth``. Modules: ``matching`` (detection <-> object),
``splits`` (datasets and folds), ``metrics`` (pure functions), ``scoring`` (per-detection records),
``runner`` (train/test orchestration), ``report`` and ``plots`` (files).
"""

from __future__ import annotations

from kinrec.evaluate.matching import MatchCriteria, Matching, match_regions
from kinrec.evaluate.report import summarize, write_report
from kinrec.evaluate.runner import EvalOptions, EvaluationRun, Recognition, evaluate_dataset
from kinrec.evaluate.splits import Split, parse_split

__all__ = ["EvalOptions", "EvaluationRun", "MatchCriteria", "Matching", "Recognition", "Split", "evaluate_dataset",
           "match_regions", "parse_split", "summarize", "write_report"]
