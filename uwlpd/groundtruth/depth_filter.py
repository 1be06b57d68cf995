"""Step 5: drop liquid nearer to the camera than ``near_m`` (a warm lid on the source)."""

from __future__ import annotations

import cv2
import numpy as np

from uwlpd.recordings.sync import Frames


def near_mask(depth_mm: np.ndarray, near_m: float) -> np.ndarray:
    """Pixels nearer than ``near_m``: bool, same shape as ``depth_mm``.

    Those with a reading nearer than ``near_m``, and the pixels without a reading next to them
    (depth cameras lose the edges of near objects, where the depth jumps).
    """
    limit = np.uint16(min(round(near_m * 1000.0), 65535))
    near = (depth_mm > 0) & (depth_mm < limit)
    frames = near.reshape(-1, *near.shape[-2:])
    grown = np.stack([cv2.dilate(f.view(np.uint8), np.ones((3, 3), np.uint8)) for f in frames]).astype(bool)
    return np.asarray(near | (grown.reshape(near.shape) & (depth_mm == 0)))


def depth_filter(liquid: np.ndarray, depth_mm: Frames, near_m: float | None) -> np.ndarray:
    """``liquid`` without the pixels nearer than ``near_m`` (unchanged when ``near_m`` is None)."""
    if near_m is None:
        return liquid
    return np.asarray(liquid & ~near_mask(np.asarray(depth_mm), near_m))
