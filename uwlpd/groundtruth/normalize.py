"""Steps 2 and 3: per-frame normalization with liquid onset, and the threshold.

Normalization and threshold are computed as one comparison per pixel: a pixel is liquid when
``(value - lo) / (hi - lo) > threshold``, that is when ``value > lo + threshold * (hi - lo)``,
with ``lo``/``hi`` the frame's range (or the onset frame's range before onset). The values can
be in any unit (thermal counts or deg C) as long as ``lo`` and ``hi`` are in the same one.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np


def frame_ranges(frames: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame min and max over the valid pixels.

    Args:
        frames: (T, H, W) registered thermal values (uint16 counts or float32 deg C).
        valid: (H, W) bool, pixels the thermal camera sees (at least one).

    Returns:
        ``(mins, maxs)``, each (T,) float64, in the unit of ``frames``.
    """
    mask = valid.astype(np.uint8)
    mins = np.empty(len(frames))
    maxs = np.empty(len(frames))
    for t, frame in enumerate(frames):
        mins[t], maxs[t], _, _ = cv2.minMaxLoc(frame, mask)
    return mins, maxs


def detect_onset(maxs_c: np.ndarray, onset_c: float) -> int | None:
    """First frame whose maximum exceeds ``onset_c``, ``None`` when there is none."""
    above = np.flatnonzero(maxs_c > onset_c)
    return int(above[0]) if above.size else None


def relative_onset(mins: np.ndarray, maxs: np.ndarray, fraction: float, rise: float) -> int | None:
    """Liquid onset of counts with no temperature scale (relative radiometry).

    With ``lo`` the median of the frame minima (the background) and ``top`` the trial's
    hottest value, the onset is the first frame whose maximum exceeds
    ``lo + fraction * (top - lo)``, provided something hotter than anything in the first frame
    entered the scene: ``top - maxs[0] > rise * (top - lo)`` (else ``None``, as for an empty
    source). Both tests compare differences of values, so any increasing affine map of the
    counts gives the same onset.

    Args:
        mins, maxs: (T,) per-frame min and max over the valid pixels, any unit.
        fraction: where between background and hottest the onset lies, 0-1.
        rise: how far above the first frame's hottest value the trial's must reach, as a
            fraction of ``top - lo``.

    >>> relative_onset(np.array([20.0, 20, 20, 20]), np.array([30.0, 30, 55, 56]), 0.8, 0.1)
    2
    >>> relative_onset(np.array([20.0, 20, 20]), np.array([47.0, 47.2, 47.1]), 0.8, 0.1) is None
    True
    """
    lo, top = float(np.median(mins)), float(np.max(maxs))
    span = top - lo
    if span <= 0 or top - float(maxs[0]) <= rise * span:
        return None
    return detect_onset(maxs, lo + fraction * span)


def onset_ranges(mins: np.ndarray, maxs: np.ndarray, onset: int) -> tuple[np.ndarray, np.ndarray]:
    """Normalization range of each frame: its own, or the onset frame's before ``onset``."""
    lo, hi = mins.astype(np.float64).copy(), maxs.astype(np.float64).copy()
    lo[:onset], hi[:onset] = lo[onset], hi[onset]
    return lo, hi


def normalize(frames: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(T, H, W) float32 in [0, 1]: each frame scaled by its range (for looking at)."""
    span = np.maximum(hi - lo, 1e-6).astype(np.float32)
    out = (frames.astype(np.float32) - lo.astype(np.float32)[:, None, None]) / span[:, None, None]
    return np.asarray(np.clip(out, 0.0, 1.0, out=out))


def threshold(normalized: np.ndarray, level: float = 0.6) -> np.ndarray:
    """Liquid where the normalized temperature is above ``level``: bool, same shape."""
    return normalized > np.float32(level)


def liquid_mask(frames: np.ndarray, lo: np.ndarray, hi: np.ndarray, level: float = 0.6) -> np.ndarray:
    """``threshold(normalize(frames, lo, hi), level)`` without the float copy: bool (T, H, W)."""
    return above_cut(frames, cut_values(lo, hi, level, frames.dtype))


def cut_values(lo: np.ndarray, hi: np.ndarray, level: float, dtype: np.dtype[Any]) -> np.ndarray:
    """(T,) per-frame value a liquid pixel exceeds: ``lo + level * (hi - lo)``, rounded down for
    integer frames (a uint16 pixel exceeds a fractional cut exactly when it exceeds its floor)."""
    cut = np.asarray(lo + level * np.maximum(hi - lo, 1e-6), np.float64)
    return np.floor(cut) if np.dtype(dtype).kind in "ui" else cut


def above_cut(frames: np.ndarray, cut: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """bool (T, H, W): pixels of each frame above its cut (into ``out`` when given)."""
    out = np.empty(frames.shape, bool) if out is None else out
    for t, frame in enumerate(frames):
        np.greater(frame, frame.dtype.type(cut[t]) if frame.dtype.kind in "ui" else cut[t], out=out[t])
    return out
