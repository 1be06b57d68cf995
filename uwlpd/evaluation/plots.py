"""PR curves to PNG (matplotlib when installed, else drawn with OpenCV) and to CSV."""

from __future__ import annotations

import csv
import importlib.util
import os
from collections.abc import Mapping

import cv2
import numpy as np

from uwlpd.evaluation.auc import pr_auc
from uwlpd.evaluation.pr import PRCurve

# Tableau-like colours, RGB.
_COLOURS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
            (140, 86, 75), (227, 119, 194), (127, 127, 127)]


def write_pr_csv(path: str | os.PathLike[str], curves: Mapping[int, PRCurve]) -> None:
    """One row per slack and threshold: ``slack_px, threshold, precision, recall``."""
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["slack_px", "threshold", "precision", "recall"])
        for slack, c in sorted(curves.items()):
            for t, p, r in zip(c.thresholds, c.precision, c.recall, strict=True):
                writer.writerow([slack, f"{t:.6g}", f"{p:.6g}", f"{r:.6g}"])


def plot_pr_curves(
    path: str | os.PathLike[str], curves: Mapping[int, PRCurve], title: str = "precision-recall",
    *, backend: str | None = None,
) -> str:
    """Write a PNG with one PR curve per slack, AUC in the legend.

    Args:
        path: output ``.png``.
        curves: slack (px) -> curve.
        title: plot title.
        backend: ``"matplotlib"`` or ``"cv2"``; default matplotlib when installed, else cv2.

    Returns:
        The backend used.
    """
    if backend is None:
        backend = "matplotlib" if importlib.util.find_spec("matplotlib") else "cv2"
    if backend == "matplotlib":
        _plot_matplotlib(path, curves, title)
    else:
        cv2.imwrite(os.fspath(path), cv2.cvtColor(render_pr_image(curves, title), cv2.COLOR_RGB2BGR))
    return backend


def _legend(slack: int, curve: PRCurve) -> str:
    return f"slack {slack} px  AUC {pr_auc(curve):.3f}"


def _plot_matplotlib(path: str | os.PathLike[str], curves: Mapping[int, PRCurve], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 5), dpi=100)
    for i, (slack, c) in enumerate(sorted(curves.items())):
        colour = np.array(_COLOURS[i % len(_COLOURS)]) / 255.0
        ax.plot(c.recall, c.precision, color=colour, label=_legend(slack, c))
    ax.set(xlim=(0, 1), ylim=(0, 1.02), xlabel="recall", ylabel="precision", title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left")
    fig.savefig(path)
    plt.close(fig)


def render_pr_image(
    curves: Mapping[int, PRCurve], title: str = "", size: tuple[int, int] = (640, 520),
) -> np.ndarray:
    """Draw PR curves with OpenCV.

    Args:
        curves: slack (px) -> curve.
        title: drawn above the axes.
        size: (width, height) of the image in pixels.

    Returns:
        (height, width, 3) uint8 RGB image.
    """
    width, height = size
    img = np.full((height, width, 3), 255, np.uint8)
    left, right, top, bottom = 60, width - 20, 40, height - 50
    font = cv2.FONT_HERSHEY_SIMPLEX

    def to_px(recall: np.ndarray, precision: np.ndarray) -> np.ndarray:
        x = left + np.clip(recall, 0, 1) * (right - left)
        y = bottom - np.clip(precision, 0, 1) * (bottom - top)
        return np.stack([x, y], axis=-1).round().astype(np.int32)

    for tick in np.linspace(0, 1, 6):
        (x, _), (_, y) = to_px(np.array([tick, 0.0]), np.array([0.0, tick]))
        cv2.line(img, (int(x), top), (int(x), bottom), (225, 225, 225), 1)
        cv2.line(img, (left, int(y)), (right, int(y)), (225, 225, 225), 1)
        cv2.putText(img, f"{tick:.1f}", (int(x) - 10, bottom + 18), font, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
        cv2.putText(img, f"{tick:.1f}", (left - 30, int(y) + 4), font, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.rectangle(img, (left, top), (right, bottom), (0, 0, 0), 1)
    cv2.putText(img, "recall", ((left + right) // 2 - 20, height - 12), font, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "precision", (5, top - 10), font, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, title, (left + 80, top - 12), font, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    for i, (slack, c) in enumerate(sorted(curves.items())):
        colour = _COLOURS[i % len(_COLOURS)]
        if not np.isnan(c.recall).any():
            points = to_px(c.recall, c.precision)
            cv2.polylines(img, [points.reshape(-1, 1, 2)], False, colour, 2, cv2.LINE_AA)
        y = bottom - 15 - 20 * (len(curves) - 1 - i)
        cv2.line(img, (left + 10, y - 4), (left + 35, y - 4), colour, 2)
        cv2.putText(img, _legend(slack, c), (left + 42, y), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    return img
