"""Synchronising streams on the color clock."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from uwlpd.errors import RecordingError
from uwlpd.meta.trial import Quality
from uwlpd.recordings.base import Recording


@dataclass(frozen=True)
class SyncResult:
    """Which frame of each stream makes up each trial frame.

    Attributes:
        time_ns: (T,) int64 color stamps of the kept frames.
        color, depth, thermal: (T,) int64 indices into each stream's frames.
        quality: dropped and unmatched frame counts and the worst residuals.
        depth_residual_ns, thermal_residual_ns: (T,) int64 |t_depth - t_color| and
            |t_thermal - t_color| of each kept frame, ns (the frame index's sync residuals).
    """

    time_ns: np.ndarray
    color: np.ndarray
    depth: np.ndarray
    thermal: np.ndarray
    quality: Quality
    depth_residual_ns: np.ndarray
    thermal_residual_ns: np.ndarray


def nearest(reference_ns: np.ndarray, stamps_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each reference stamp, the index of the nearest stamp and the absolute residual, ns.

    Both inputs are sorted (N,) and (M,) int64, M >= 1. Ties go to the earlier stamp.
    """
    right = np.clip(np.searchsorted(stamps_ns, reference_ns), 0, len(stamps_ns) - 1)
    left = np.clip(right - 1, 0, len(stamps_ns) - 1)
    d_left = np.abs(reference_ns - stamps_ns[left])
    d_right = np.abs(stamps_ns[right] - reference_ns)
    pick = np.where(d_left <= d_right, left, right)
    return pick, np.minimum(d_left, d_right)


def frame_period_ns(stamps_ns: np.ndarray) -> int:
    """Nominal frame period of a stream: the median stamp difference, ns."""
    if len(stamps_ns) < 2:
        raise RecordingError("a stream needs at least 2 frames to find its frame period")
    return int(np.median(np.diff(stamps_ns)))


def synchronise(recording: Recording, tolerance_ns: int | None = None) -> SyncResult:
    """Match the nearest depth and thermal frame to every color frame.

    Args:
        recording: the decoded streams.
        tolerance_ns: largest accepted |t_other - t_color|; default half a color frame period.
            A color frame without a depth or thermal frame within it is left out.

    Returns:
        The kept frames and the Quality figures (dropped color frames are gaps of more than
        1.5 periods in the color clock).
    """
    color = recording.color.stamps_ns
    period = frame_period_ns(color)
    tol = period // 2 if tolerance_ns is None else int(tolerance_ns)
    depth_idx, depth_res = nearest(color, recording.depth.stamps_ns)
    thermal_idx, thermal_res = nearest(color, recording.thermal.stamps_ns)
    depth_ok, thermal_ok = depth_res <= tol, thermal_res <= tol
    keep = depth_ok & thermal_ok
    if not keep.any():
        raise RecordingError(
            f"{recording.path}: no color frame has both a depth and a thermal frame within "
            f"{tol / 1e6:.1f} ms; are the clocks of the streams the same?"
        )
    gaps = np.diff(color)
    dropped = int(np.sum(np.maximum(np.rint(gaps / period).astype(np.int64) - 1, 0)))
    quality = Quality(
        frames=int(keep.sum()), dropped_color=dropped,
        unmatched_depth=int((~depth_ok).sum()), unmatched_thermal=int((~thermal_ok).sum()),
        max_residual_depth_ns=int(depth_res[keep].max()), max_residual_thermal_ns=int(thermal_res[keep].max()),
    )
    kept = np.flatnonzero(keep)
    return SyncResult(color[kept], kept, depth_idx[kept], thermal_idx[kept], quality,
                      depth_res[kept].astype(np.int64), thermal_res[kept].astype(np.int64))


class Reindexed:
    """Frames of a stream in the order of an index array, gathered only when read.

    ``Reindexed(frames, index)[k]`` is ``frames[index[k]]``; slices and index arrays work the
    same way. Writing a synchronised trial block by block then gathers each block once, instead
    of copying whole streams first.
    """

    def __init__(self, frames: np.ndarray, index: np.ndarray) -> None:
        self._frames = frames
        self._index = np.asarray(index, dtype=np.int64)

    @property
    def shape(self) -> tuple[int, ...]:
        return (len(self._index), *self._frames.shape[1:])

    @property
    def dtype(self) -> np.dtype[Any]:
        return self._frames.dtype

    @property
    def ndim(self) -> int:
        return self._frames.ndim

    def __len__(self) -> int:
        return len(self._index)

    def __getitem__(self, key: Any) -> np.ndarray:
        if isinstance(key, tuple):
            return self[key[0]][(slice(None), *key[1:])] if not isinstance(key[0], (int, np.integer)) \
                else self[key[0]][key[1:]]
        picked = self._index[key]
        out: np.ndarray = self._frames[int(picked)] if np.ndim(picked) == 0 else self._frames[picked]
        return out

    def __iter__(self) -> Iterator[np.ndarray]:
        for i in self._index:
            yield self._frames[int(i)]

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        out = self._frames[self._index]
        return out.astype(dtype) if dtype is not None else out


Frames = np.ndarray | Reindexed
"""A stack of frames (T, ...): an array, or a lazily gathered :class:`Reindexed` one."""


def reindexed(frames: np.ndarray, index: np.ndarray) -> Frames:
    """``frames`` in ``index`` order: a view when ``index`` is a contiguous range, else lazy."""
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return frames[int(index[0]):int(index[0]) + len(index)]
    return Reindexed(frames, index)
