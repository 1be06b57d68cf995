"""Captions that fit their image, and PNG writing errors."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from uwlpd.errors import ImageWriteError
from uwlpd.viz.images import FONT, LABEL_MARGIN_PX, LABEL_SCALE, fit_text, label, write_png

LONG_SIM_ID = "scene10_render_v3_N_NW_low_far_5_6_02_133_True"


def test_short_text_keeps_the_full_size() -> None:
    layout = fit_text("r0  frame 3", 300)
    assert layout.lines == ("r0  frame 3",) and layout.scale == LABEL_SCALE


@pytest.mark.parametrize("width_px", [480, 320, 200, 120, 48])
def test_long_sim_id_fits(width_px: int) -> None:
    """Each line, as OpenCV measures it, is no wider than the room; nothing of the text is lost."""
    text = f"{LONG_SIM_ID}  frame 56"
    layout = fit_text(text, width_px)
    widths = [cv2.getTextSize(line, FONT, layout.scale, layout.thickness)[0][0] for line in layout.lines]
    assert max(widths) <= width_px and "".join(layout.lines) == text
    assert len(layout.lines) == 1 or layout.scale < LABEL_SCALE  # shrinks before it wraps


def test_label_ink_stays_inside_the_panel() -> None:
    """Drawn on a panel of the sim's width, the caption's pixels stop short of its right edge."""
    width = 320
    panel = label(np.zeros((240, width, 3), np.uint8), f"{LONG_SIM_ID}  frame 56")
    ink = np.nonzero((panel > 0).any(axis=-1).any(axis=0))[0]
    assert ink.size and ink.max() < width - LABEL_MARGIN_PX // 2
    full = np.zeros((40, 2000, 3), np.uint8)  # the same text unfitted runs far past the panel
    cv2.putText(full, LONG_SIM_ID, (8, 22), FONT, LABEL_SCALE, (255, 255, 255), 2)
    assert np.nonzero(full.any(axis=(0, 2)))[0].max() > width


def test_write_png_error_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "missing" / "x.png"
    with pytest.raises(ImageWriteError, match=r"missing/x\.png"):
        write_png(path, np.zeros((4, 4, 3), np.uint8))
