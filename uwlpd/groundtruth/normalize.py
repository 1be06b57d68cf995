"""Steps 2 and 3: per-frame normalization with liquid onset, and the threshold."""

from __future__ import annotations

import numpy as np


def frame_ranges(temps_c: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame min and max over the valid pixels.

    Args:
        temps_c: (T, H, W) float32 registered temperatures, deg C.
        valid: (H, W) bool, pixels the thermal camera sees (at least one).

    Returns:
        ``(mins, maxs)``, each (T,) float32.
    """
    inside = temps_c[:, valid]
    return inside.min(axis=1), inside.max(axis=1)


def detect_onset(maxs_c: np.ndarray, onset_c: float) -> int | None:
    """First frame whose maximum exceeds ``onset_c``, ``None`` when there is none."""
    above = np.flatnonzero(maxs_c > onset_c)
    return int(above[0]) if above.size else None


def normalize(
    temps_c: np.ndarray, mins: np.ndarray, maxs: np.ndarray, onset: int | None
) -> np.ndarray:
    """Scale each frame to [0, 1] by its own min/max; frames before ``onset`` use the onset frame's.

    Args:
        temps_c: (T, H, W) float32. mins, maxs: (T,) per-frame range. onset: first liquid frame,
            or ``None``: no liquid at all, every value becomes 0.

    Returns:
        (T, H, W) float32 in [0, 1].
    """
    if onset is None:
        return np.zeros_like(temps_c, dtype=np.float32)
    lo, hi = mins.astype(np.float32).copy(), maxs.astype(np.float32).copy()
    lo[:onset], hi[:onset] = lo[onset], hi[onset]
    span = np.maximum(hi - lo, np.float32(1e-6))
    out = (temps_c - lo[:, None, None]) / span[:, None, None]
    return np.clip(out, 0.0, 1.0, out=out)


def threshold(normalized: np.ndarray, level: float = 0.6) -> np.ndarray:
    """Liquid where the normalized temperature is above ``level``: bool, same shape."""
    return normalized > np.float32(level)
