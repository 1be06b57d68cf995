"""PR curves to CSV."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from uwlpd.evaluation import PRCurve, precision_recall_curves, write_pr_csv


def curves() -> dict[int, PRCurve]:
    rng = np.random.default_rng(0)
    truth = np.zeros((2, 30, 40), np.uint8)
    truth[:, 10:20, 15:25] = 1
    pred = np.clip(truth * 0.4 + rng.random(truth.shape) * 0.6, 0, 1)
    return precision_recall_curves(pred, truth, (0, 2))


def test_csv(tmp_path: Path) -> None:
    path = tmp_path / "pr.csv"
    write_pr_csv(path, curves())
    rows = list(csv.DictReader(path.open()))
    assert len(rows) == 2 * 101 and set(rows[0]) == {"slack_px", "threshold", "precision", "recall"}
    assert [r["slack_px"] for r in rows[::101]] == ["0", "2"]
