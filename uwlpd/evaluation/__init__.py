"""Evaluation: precision–recall with slack (linear time), AUC, plots and CSV.

Pure numpy and OpenCV; torch is not needed here.
"""

from uwlpd.evaluation.auc import pr_auc
from uwlpd.evaluation.plots import plot_pr_curves, render_pr_image, write_pr_csv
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

__all__ = [
    "DEFAULT_SLACKS_PX", "PRCounts", "PRCurve", "default_thresholds", "plot_pr_curves", "pr_auc",
    "precision_recall", "precision_recall_bruteforce", "precision_recall_curves", "render_pr_image",
    "threshold_codes", "write_pr_csv",
]
