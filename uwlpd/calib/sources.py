"""Where calibration frames come from: a board recording, or a folder of image pairs."""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from dataclasses import dataclass

import cv2
import numpy as np

from uwlpd.errors import CalibrationError
from uwlpd.recordings.open import open_recording
from uwlpd.recordings.sync import frame_period_ns, nearest

PAIR_PREFIXES = (("color", "thermal"), ("left", "right"))
"""File name prefixes of a folder of pairs: ``color07.png`` + ``thermal07.tiff``, or left/right."""

_IMAGE = re.compile(r"^(?P<prefix>[A-Za-z]+)[_-]?(?P<key>\w*?)\.(png|jpe?g|tiff?|bmp)$", re.IGNORECASE)


@dataclass(frozen=True)
class BoardFrame:
    """One calibration view: a color image and the thermal image taken with it.

    Attributes:
        name: frame name for reports (file key or ``frame_0042``).
        color: (H, W, 3) uint8 RGB or (H, W) uint8 gray.
        thermal: (h, w) uint16 counts or uint8 gray.
    """

    name: str
    color: np.ndarray
    thermal: np.ndarray


def is_pair_folder(path: str) -> bool:
    """Whether ``path`` is a directory of color/thermal (or left/right) image pairs."""
    return os.path.isdir(path) and bool(_pairs(path))


def _pairs(path: str) -> list[tuple[str, str, str]]:
    files: dict[tuple[str, str], str] = {}
    for name in sorted(os.listdir(path)):
        match = _IMAGE.match(name)
        if match:
            files[(match["prefix"].lower(), match["key"])] = name
    for color_prefix, thermal_prefix in PAIR_PREFIXES:
        keys = sorted(k for p, k in files if p == color_prefix and (thermal_prefix, k) in files)
        if keys:
            return [(k, files[(color_prefix, k)], files[(thermal_prefix, k)]) for k in keys]
    return []


def frames_from_folder(path: str) -> Iterator[BoardFrame]:
    """Image pairs of a folder, matched by the key after the prefix (``left07`` + ``right07``)."""
    pairs = _pairs(path)
    if not pairs:
        raise CalibrationError(
            f"{path}: no image pairs; name them color<key>.<ext> + thermal<key>.<ext> or left<key> + right<key>"
        )
    for key, color_name, thermal_name in pairs:
        color = cv2.imread(os.path.join(path, color_name), cv2.IMREAD_UNCHANGED)
        thermal = cv2.imread(os.path.join(path, thermal_name), cv2.IMREAD_UNCHANGED)
        if color is None or thermal is None:
            bad = color_name if color is None else thermal_name
            raise CalibrationError(f"{os.path.join(path, bad)}: not a readable image")
        if color.ndim == 3:
            color = cv2.cvtColor(color, cv2.COLOR_BGR2RGB)
        if thermal.ndim == 3:
            thermal = cv2.cvtColor(thermal, cv2.COLOR_BGR2GRAY)
        yield BoardFrame(key or color_name, color, thermal)


def frames_from_recording(path: str, every: int = 1) -> Iterator[BoardFrame]:
    """Color frames of a board recording with the nearest thermal frame (within half a period)."""
    rec = open_recording(path)
    color, thermal = rec.color, rec.thermal
    index, residual = nearest(color.stamps_ns, thermal.stamps_ns)
    tolerance = frame_period_ns(color.stamps_ns) // 2
    for i in range(0, len(color), max(1, every)):
        if residual[i] <= tolerance:
            yield BoardFrame(f"frame_{i:04d}", color.frames[i], thermal.frames[index[i]])


def board_frames(path: str, every: int = 1) -> Iterator[BoardFrame]:
    """Frames of a recording or of a folder of pairs, whichever ``path`` is."""
    if is_pair_folder(path):
        return frames_from_folder(path)
    return frames_from_recording(path, every)
