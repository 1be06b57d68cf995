"""Building blocks of every picture: tint a mask, false colour, a caption that fits, write a PNG.

Images are (H, W, 3) uint8 RGB throughout; OpenCV's BGR order appears only inside
:func:`write_png`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import cv2
import numpy as np

from uwlpd.errors import ImageWriteError

LIQUID_RGB = np.array([0, 200, 255], np.float32)
"""Tint of the liquid mask, RGB."""
FONT = cv2.FONT_HERSHEY_SIMPLEX
LABEL_SCALE = 0.6
"""Font scale of a caption that fits at full size (about 13 px cap height)."""
LABEL_MIN_SCALE = 0.35
"""Smallest font scale before a caption wraps onto more lines."""
LABEL_MARGIN_PX = 8
"""Space between a caption and the image's left and right edges, px."""
_BREAKS = "_- "


def overlay_mask(color: np.ndarray, mask: np.ndarray, alpha: float = 0.55) -> np.ndarray:
    """(H, W, 3) uint8: ``color`` tinted where ``mask`` is set, with the mask's outline."""
    out = color.astype(np.float32)
    m = mask.astype(bool)
    out[m] = (1 - alpha) * out[m] + alpha * LIQUID_RGB
    edges = cv2.morphologyEx(m.astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)).astype(bool)
    out[edges] = LIQUID_RGB
    return out.astype(np.uint8)


def colorize(values: np.ndarray, valid: np.ndarray, lo: float, hi: float, cmap: int) -> np.ndarray:
    """(H, W, 3) uint8 RGB false colour of ``values`` scaled from [lo, hi]; invalid pixels black."""
    scaled = np.clip((values.astype(np.float32) - lo) / max(hi - lo, 1e-6), 0, 1)
    rgb = cv2.cvtColor(cv2.applyColorMap((scaled * 255).astype(np.uint8), cmap), cv2.COLOR_BGR2RGB)
    rgb[~valid.astype(bool)] = 0
    return np.asarray(rgb, np.uint8)


@dataclass(frozen=True)
class TextLayout:
    """How a caption is drawn: its lines, the font scale and stroke thickness (px)."""

    lines: tuple[str, ...]
    scale: float
    thickness: int

    def line_size(self, line: str) -> tuple[int, int]:
        """(width, height) of one line as OpenCV draws it, px (height without the descent)."""
        (w, h), _ = cv2.getTextSize(line, FONT, self.scale, self.thickness)
        return int(w), int(h)

    @property
    def line_height_px(self) -> int:
        """Distance between the baselines of two lines, px."""
        return round(self.line_size("Ag")[1] * 1.6)


def fit_text(text: str, width_px: int) -> TextLayout:
    """Lay out ``text`` to fit ``width_px``: shrink the font down to :data:`LABEL_MIN_SCALE`, then
    wrap at ``_``, ``-`` or spaces (a part still too wide is cut between characters).

    Every line of the result is at most ``width_px`` wide as :func:`cv2.getTextSize` measures it
    (except a single character wider than that, which no layout can help).
    """
    scale = LABEL_SCALE
    while True:
        layout = TextLayout((text,), scale, 2 if scale >= 0.5 else 1)
        if layout.line_size(text)[0] <= width_px:
            return layout
        if scale <= LABEL_MIN_SCALE:
            return TextLayout(tuple(_wrap(text, width_px, layout)), layout.scale, layout.thickness)
        scale = max(LABEL_MIN_SCALE, round(scale - 0.05, 2))


def _wrap(text: str, width_px: int, layout: TextLayout) -> list[str]:
    def fits(line: str) -> bool:
        return layout.line_size(line)[0] <= width_px

    lines: list[str] = []
    line = ""
    for part in _parts(text):
        if fits(line + part):
            line += part
            continue
        if line:
            lines.append(line)
        line = ""
        for char in part:  # a part too wide for a line of its own is cut between characters
            if line and not fits(line + char):
                lines.append(line)
                line = ""
            line += char
    return [*lines, line] if line else lines


def _parts(text: str) -> list[str]:
    """``text`` cut after every break character: ``"a_b c"`` -> ``["a_", "b ", "c"]``."""
    parts, start = [], 0
    for i, char in enumerate(text):
        if char in _BREAKS:
            parts.append(text[start:i + 1])
            start = i + 1
    return [*parts, text[start:]] if start < len(text) else parts


def label(image: np.ndarray, text: str) -> np.ndarray:
    """A copy of ``image`` with ``text`` at its top left, white on a dark outline, fitted to its width."""
    layout = fit_text(text, image.shape[1] - 2 * LABEL_MARGIN_PX)
    ink = np.zeros(image.shape[:2], np.uint8)
    for i, line in enumerate(layout.lines):
        origin = (LABEL_MARGIN_PX, 8 + layout.line_size("Ag")[1] + i * layout.line_height_px)
        cv2.putText(ink, line, origin, FONT, layout.scale, 255, layout.thickness, cv2.LINE_AA)
    # the outline is the ink grown by a pixel: drawn with a thicker pen, Hershey glyphs would move
    outline = cv2.dilate(ink, np.ones((3, 3), np.uint8)).astype(np.float32)[..., None] / 255.0
    alpha = ink.astype(np.float32)[..., None] / 255.0
    out = image.astype(np.float32) * (1.0 - outline)
    return np.asarray(out * (1.0 - alpha) + 255.0 * alpha, np.uint8)


def write_png(path: str | os.PathLike[str], rgb: np.ndarray, *, compression: int | None = None) -> None:
    """Write an (H, W, 3) uint8 RGB image as PNG.

    Args:
        path: the ``.png`` to write.
        rgb: the image.
        compression: zlib level 0-9 (9: smallest, slowest); default OpenCV's (fast).

    Raises:
        ImageWriteError: OpenCV could not write the file (missing folder, not writable).
    """
    try:
        flags = [] if compression is None else [cv2.IMWRITE_PNG_COMPRESSION, compression]
        ok = cv2.imwrite(os.fspath(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), flags)
    except cv2.error as exc:
        raise ImageWriteError(f"{os.fspath(path)}: could not write the image ({exc})") from exc
    if not ok:
        raise ImageWriteError(f"{os.fspath(path)}: could not write the image; does its folder exist?")
