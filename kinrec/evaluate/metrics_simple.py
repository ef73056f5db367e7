"""Alias kept for ``bench/bench_recognize_views.py``; use ``kinrec.evaluate.metrics`` instead."""

from kinrec.evaluate.metrics import roc_auc

__all__ = ["roc_auc"]
