"""PR curves as a CSV table."""

from __future__ import annotations

import csv
import os
from collections.abc import Mapping

from uwlpd.evaluation.pr import PRCurve


def write_pr_csv(path: str | os.PathLike[str], curves: Mapping[int, PRCurve]) -> None:
    """One row per slack and threshold: ``slack_px, threshold, precision, recall``."""
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["slack_px", "threshold", "precision", "recall"])
        for slack, c in sorted(curves.items()):
            for t, p, r in zip(c.thresholds, c.precision, c.recall, strict=True):
                writer.writerow([slack, f"{t:.6g}", f"{p:.6g}", f"{r:.6g}"])
