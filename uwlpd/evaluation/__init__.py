"""Evaluation: precision–recall with slack (linear time), AUC and CSV.

Pure numpy and OpenCV; torch is not needed here. PR plots are pictures: :mod:`uwlpd.viz.pr`.
"""

from uwlpd.evaluation.auc import pr_auc
from uwlpd.evaluation.pr import (
    DEFAULT_SLACKS_PX,
    PRCounts,
    PRCurve,
    default_thresholds,
    precision_recall,
    precision_recall_bruteforce,
    precision_recall_curves,
    threshold_codes,
)
from uwlpd.evaluation.table import write_pr_csv

__all__ = [
    "DEFAULT_SLACKS_PX", "PRCounts", "PRCurve", "default_thresholds", "pr_auc", "precision_recall",
    "precision_recall_bruteforce", "precision_recall_curves", "threshold_codes", "write_pr_csv",
]
