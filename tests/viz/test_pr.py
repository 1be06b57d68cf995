"""PR curves to PNG: matplotlib when installed, OpenCV otherwise; the legend never covers a curve."""

from __future__ import annotations

import builtins
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from uwlpd.errors import MissingDependencyError
from uwlpd.evaluation import PRCurve, precision_recall_curves
from uwlpd.viz.pr import PR_SIZE_PX, legend_text, plot_pr_curves, pr_figure, render_pr_image


def curves(slacks: tuple[int, ...] = (0, 2)) -> dict[int, PRCurve]:
    rng = np.random.default_rng(0)
    truth = np.zeros((2, 30, 40), np.uint8)
    truth[:, 10:20, 15:25] = 1
    pred = np.clip(truth * 0.4 + rng.random(truth.shape) * 0.6, 0, 1)
    return precision_recall_curves(pred, truth, slacks)


def test_png_written_by_matplotlib(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    path = tmp_path / "pr.png"
    assert plot_pr_curves(path, curves(), "test") == "matplotlib"
    image = cv2.imread(str(path))
    assert image is not None and image.shape == (PR_SIZE_PX[1], PR_SIZE_PX[0], 3)
    assert (image != 255).any(axis=-1).mean() > 0.02  # something was drawn


def test_matplotlib_legend_lies_outside_the_axes() -> None:
    """The legend's box, as drawn, does not overlap the axes' box, so it cannot cover a curve;
    and it is inside the figure, so nothing of it is cut off."""
    pytest.importorskip("matplotlib")
    fig = pr_figure(curves((0, 1, 2, 4, 8)), "a title")
    fig.draw_without_rendering()  # runs the constrained layout, as savefig does
    (ax,) = fig.axes
    (legend,) = fig.legends
    texts = [t.get_text() for t in legend.get_texts()]
    assert len(texts) == 5 and texts[0].startswith("slack 0 px  AUC 0.")
    box, axes, figure = legend.get_window_extent(), ax.get_window_extent(), fig.bbox
    assert not box.overlaps(axes), (box, axes)
    assert figure.x0 <= box.x0 and box.x1 <= figure.x1 and figure.y0 <= box.y0 and box.y1 <= figure.y1
    width, height = fig.canvas.get_width_height()
    assert (width, height) == PR_SIZE_PX


def test_explicit_matplotlib_names_the_install_command(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    real_import = builtins.__import__

    def no_matplotlib(name: str, *args: Any, **kwargs: Any) -> Any:
        if name.split(".")[0] == "matplotlib":
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_matplotlib)
    monkeypatch.setattr("importlib.import_module", lambda name: no_matplotlib(name))
    with pytest.raises(MissingDependencyError, match=r"pip install 'uwlpd\[viz\]'"):
        plot_pr_curves(tmp_path / "pr.png", curves(), backend="matplotlib")


def test_cv2_fallback_written(tmp_path: Path) -> None:
    path = tmp_path / "pr.png"
    assert plot_pr_curves(path, curves(), "test", backend="cv2") == "cv2"
    image = cv2.imread(str(path))
    assert image is not None and image.shape == (PR_SIZE_PX[1], PR_SIZE_PX[0], 3)


def test_cv2_legend_is_right_of_the_axes() -> None:
    """Against the same plot without curves, the curves change the inside of the axes but no black
    legend text lands there: the legend is drawn right of the axes' frame."""
    image, empty = render_pr_image(curves(), "t"), render_pr_image({}, "t")
    changed = (image != empty).any(axis=-1)
    dark = (image < 80).all(axis=-1) & changed
    frame_right = int(np.nonzero((empty[45, :] == 0).all(axis=-1))[0].max())  # the axes' right edge
    inside = np.s_[41:PR_SIZE_PX[1] - 51, 61:frame_right]
    assert changed[inside].any() and not dark[inside].any()
    assert dark[:, frame_right + 1:].any()  # the legend's text


def test_legend_text_without_liquid() -> None:
    nan = np.full(3, np.nan)
    curve = PRCurve(thresholds=np.linspace(0, 1, 3), precision=nan, recall=nan, slack_px=4, true_px=0)
    assert legend_text(4, curve) == "slack 4 px  AUC n/a"
