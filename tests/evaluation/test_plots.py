"""PR curves to PNG and CSV."""

from __future__ import annotations

import csv
from pathlib import Path

import cv2
import numpy as np

from uwlpd.evaluation import PRCurve, plot_pr_curves, precision_recall_curves, render_pr_image, write_pr_csv


def curves() -> dict[int, PRCurve]:
    rng = np.random.default_rng(0)
    truth = np.zeros((2, 30, 40), np.uint8)
    truth[:, 10:20, 15:25] = 1
    pred = np.clip(truth * 0.4 + rng.random(truth.shape) * 0.6, 0, 1)
    return precision_recall_curves(pred, truth, (0, 2))


def test_png_written(tmp_path: Path) -> None:
    path = tmp_path / "pr.png"
    backend = plot_pr_curves(path, curves(), "test")
    image = cv2.imread(str(path))
    assert backend in ("matplotlib", "cv2") and image is not None and image.ndim == 3


def test_cv2_image_has_curves() -> None:
    image = render_pr_image(curves(), "t", size=(320, 260))
    assert image.shape == (260, 320, 3) and image.dtype == np.uint8
    assert (image != 255).any(axis=-1).mean() > 0.02  # something was drawn


def test_csv(tmp_path: Path) -> None:
    path = tmp_path / "pr.csv"
    write_pr_csv(path, curves())
    rows = list(csv.DictReader(path.open()))
    assert len(rows) == 2 * 101 and set(rows[0]) == {"slack_px", "threshold", "precision", "recall"}
