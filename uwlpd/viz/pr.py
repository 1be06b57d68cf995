"""PR curves to PNG: with matplotlib (the ``viz`` extra) when installed, else drawn with OpenCV.

Both draw one curve per slack with its AUC in a legend placed to the right of the axes, so the
legend never covers a curve. The OpenCV drawing is kept as the fallback on purpose: an evaluation
or a training run that ends with its plot should not fail at the last step because a plotting
library is missing; ask for ``backend="matplotlib"`` to make it required.
"""

from __future__ import annotations

import importlib.util
import math
import os
from collections.abc import Mapping
from typing import TYPE_CHECKING, Literal

import cv2
import numpy as np

from uwlpd.errors import require
from uwlpd.evaluation.auc import pr_auc
from uwlpd.evaluation.pr import PRCurve
from uwlpd.viz.images import write_png

if TYPE_CHECKING:
    from matplotlib.figure import Figure

Backend = Literal["matplotlib", "cv2"]
PR_SIZE_PX = (800, 500)
"""(width, height) of a PR plot, px, with either backend."""
DPI = 100
# Tableau-like colours, RGB.
_COLOURS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
            (140, 86, 75), (227, 119, 194), (127, 127, 127)]


def plot_pr_curves(
    path: str | os.PathLike[str], curves: Mapping[int, PRCurve], title: str = "precision-recall",
    *, backend: Backend | None = None,
) -> Backend:
    """Write a PNG of :data:`PR_SIZE_PX` with one PR curve per slack, AUC in the legend.

    Args:
        path: output ``.png``.
        curves: slack (px) -> curve.
        title: plot title.
        backend: ``"matplotlib"`` or ``"cv2"``; default matplotlib when installed, else cv2.

    Returns:
        The backend used.

    Raises:
        MissingDependencyError: ``backend="matplotlib"`` and matplotlib is not installed (the
            message gives ``pip install 'uwlpd[viz]'``).
        ImageWriteError: OpenCV could not write the PNG.
    """
    if backend is None:
        backend = "matplotlib" if importlib.util.find_spec("matplotlib") else "cv2"
    if backend == "matplotlib":
        pr_figure(curves, title).savefig(os.fspath(path), format="png")
    else:
        write_png(path, render_pr_image(curves, title))
    return backend


def legend_text(slack: int, curve: PRCurve) -> str:
    """The legend entry of one curve: ``"slack 2 px  AUC 0.812"`` (``n/a`` without liquid)."""
    auc = pr_auc(curve)
    return f"slack {slack} px  AUC {'n/a' if math.isnan(auc) else f'{auc:.3f}'}"


def pr_figure(curves: Mapping[int, PRCurve], title: str = "precision-recall") -> Figure:
    """The matplotlib figure of :func:`plot_pr_curves` (no pyplot, no global state).

    The legend sits outside the axes, at their right; the layout is constrained so the figure
    keeps :data:`PR_SIZE_PX`.

    Raises:
        MissingDependencyError: matplotlib is not installed.
    """
    require("matplotlib", "viz")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(PR_SIZE_PX[0] / DPI, PR_SIZE_PX[1] / DPI), dpi=DPI, layout="constrained")
    ax = fig.add_subplot()
    for i, (slack, c) in enumerate(sorted(curves.items())):
        colour = tuple(v / 255.0 for v in _COLOURS[i % len(_COLOURS)])
        ax.plot(c.recall, c.precision, color=colour, linewidth=1.8, label=legend_text(slack, c))
    ax.set(xlim=(0, 1), ylim=(0, 1.02), xlabel="recall", ylabel="precision")
    ax.set_title(title, wrap=True)
    ax.grid(alpha=0.3)
    if curves:  # a figure legend "outside" is a box of its own in the constrained layout
        fig.legend(loc="outside right upper", frameon=False)
    return fig


def render_pr_image(curves: Mapping[int, PRCurve], title: str = "", size: tuple[int, int] = PR_SIZE_PX) -> np.ndarray:
    """Draw PR curves with OpenCV, the legend to the right of the axes.

    Args:
        curves: slack (px) -> curve.
        title: drawn above the axes.
        size: (width, height) of the image in pixels.

    Returns:
        (height, width, 3) uint8 RGB image.
    """
    width, height = size
    img = np.full((height, width, 3), 255, np.uint8)
    legend_px = min(230, width // 3)
    left, top, bottom = 60, 40, height - 50
    right = max(left + 10, width - legend_px - 20)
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
        x, y = right + 15, top + 12 + 20 * i
        cv2.line(img, (x, y - 4), (x + 22, y - 4), colour, 2)
        cv2.putText(img, legend_text(slack, c), (x + 28, y), font, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    return img
