"""Step 5: drop liquid nearer to the camera than ``near_m`` (a warm lid on the source)."""

from __future__ import annotations

import numpy as np

from uwlpd.recordings.sync import Frames


def near_mask(depth_mm: np.ndarray, near_m: float) -> np.ndarray:
    """Pixels with a depth reading nearer than ``near_m``: bool, same shape as ``depth_mm``."""
    limit = np.uint16(min(round(near_m * 1000.0), 65535))
    return (depth_mm > 0) & (depth_mm < limit)


def depth_filter(liquid: np.ndarray, depth_mm: Frames, near_m: float | None) -> np.ndarray:
    """``liquid`` without the pixels nearer than ``near_m`` (unchanged when ``near_m`` is None)."""
    if near_m is None:
        return liquid
    return np.asarray(liquid & ~near_mask(np.asarray(depth_mm), near_m))
