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
DEPTH_PREFIX = "depth"
"""Optional third image of a pair: ``depth07.png``, uint16 mm registered to color."""

_IMAGE = re.compile(r"^(?P<prefix>[A-Za-z]+)[_-]?(?P<key>\w*?)\.(png|jpe?g|tiff?|bmp)$", re.IGNORECASE)


@dataclass(frozen=True)
class BoardFrame:
    """One calibration view: a color image and the thermal image taken with it.

    Attributes:
        name: frame name for reports (file key or ``frame_0042``).
        color: (H, W, 3) uint8 RGB or (H, W) uint8 gray.
        thermal: (h, w) uint16 counts or uint8 gray.
        depth: (H, W) uint16 mm registered to color (0 = no reading), or ``None``.
    """

    name: str
    color: np.ndarray
    thermal: np.ndarray
    depth: np.ndarray | None = None


def is_pair_folder(path: str) -> bool:
    """Whether ``path`` is a directory of color/thermal (or left/right) image pairs."""
    return os.path.isdir(path) and bool(_pairs(path))


def _pairs(path: str) -> list[tuple[str, str, str, str | None]]:
    files: dict[tuple[str, str], str] = {}
    for name in sorted(os.listdir(path)):
        match = _IMAGE.match(name)
        if match:
            files[(match["prefix"].lower(), match["key"])] = name
    for color_prefix, thermal_prefix in PAIR_PREFIXES:
        keys = sorted(k for p, k in files if p == color_prefix and (thermal_prefix, k) in files)
        if keys:
            return [(k, files[(color_prefix, k)], files[(thermal_prefix, k)], files.get((DEPTH_PREFIX, k)))
                    for k in keys]
    return []


def frames_from_folder(path: str) -> Iterator[BoardFrame]:
    """Image pairs of a folder, matched by the key after the prefix (``left07`` + ``right07``)."""
    pairs = _pairs(path)
    if not pairs:
        raise CalibrationError(
            f"{path}: no image pairs; name them color<key>.<ext> + thermal<key>.<ext> or left<key> + right<key>"
        )
    for key, color_name, thermal_name, depth_name in pairs:
        color = cv2.imread(os.path.join(path, color_name), cv2.IMREAD_UNCHANGED)
        thermal = cv2.imread(os.path.join(path, thermal_name), cv2.IMREAD_UNCHANGED)
        if color is None or thermal is None:
            bad = color_name if color is None else thermal_name
            raise CalibrationError(f"{os.path.join(path, bad)}: not a readable image")
        depth = None if depth_name is None else _read_depth(os.path.join(path, depth_name), color.shape[:2])
        if color.ndim == 3:
            color = cv2.cvtColor(color, cv2.COLOR_BGR2RGB)
        if thermal.ndim == 3:
            thermal = cv2.cvtColor(thermal, cv2.COLOR_BGR2GRAY)
        yield BoardFrame(key or color_name, color, thermal, depth)


def _read_depth(path: str, shape: tuple[int, ...]) -> np.ndarray:
    depth = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if depth is None or depth.dtype != np.uint16 or depth.shape != shape:
        raise CalibrationError(f"{path}: a depth image must be a uint16 (mm) image the size of its color image")
    return np.asarray(depth)


def frames_from_recording(path: str, every: int = 1) -> Iterator[BoardFrame]:
    """Color frames of a board recording with the nearest thermal and depth frames (within half a
    period; depth ``None`` where none is that near)."""
    rec = open_recording(path)
    color, thermal, depth = rec.color, rec.thermal, rec.depth
    index, residual = nearest(color.stamps_ns, thermal.stamps_ns)
    depth_index, depth_residual = nearest(color.stamps_ns, depth.stamps_ns)
    tolerance = frame_period_ns(color.stamps_ns) // 2
    for i in range(0, len(color), max(1, every)):
        if residual[i] <= tolerance:
            near = depth_residual[i] <= tolerance
            yield BoardFrame(f"frame_{i:04d}", color.frames[i], thermal.frames[index[i]],
                             depth.frames[depth_index[i]] if near else None)


def board_frames(path: str, every: int = 1) -> Iterator[BoardFrame]:
    """Frames of a recording or of a folder of pairs, whichever ``path`` is."""
    if is_pair_folder(path):
        return frames_from_folder(path)
    return frames_from_recording(path, every)
