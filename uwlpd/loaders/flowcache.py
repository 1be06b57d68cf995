"""Optical flow cached in the dataset: ``cache/flow`` per trial, written by ``uwlpd precompute flow``.

``cache/flow`` is (T, H, W, 3) float16: per frame the loaders' flow channels — sin(angle),
cos(angle), magnitude in pixels (:func:`uwlpd.loaders.inputs.flow_channels`) — channel last, at
the loader's working size (W, H) (default 400x300): the color frame is resized like the loaders
resize it (:func:`~uwlpd.loaders.inputs.resize_image`), turned gray, and Farneback runs with the
paper's parameters against the previous frame (the next one for frame 0). Its attrs record what
it was made with (``size`` [W, H], ``farneback``, ``channels``, ``cache_version``); a loader uses
the cache only when these match what it is asked for, and computes flow itself otherwise.
float16 keeps sin/cos to ~5e-4 and magnitudes to ~0.05 % (relative).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from uwlpd.loaders import inputs as I
from uwlpd.loaders.selection import select_trials
from uwlpd.progress import Progress, ProgressTask
from uwlpd.store.dataset import open_dataset
from uwlpd.store.writer import DatasetWriter

FLOW_CACHE = "cache/flow"
"""Name of the cached flow array in a trial."""

FLOW_CACHE_VERSION = 1
FLOW_CHANNELS = ("sin", "cos", "magnitude")


def flow_cache_attrs(size: tuple[int, int]) -> dict[str, Any]:
    """The attrs ``cache/flow`` is written with (and checked against when read)."""
    return {
        "description": "optical flow per frame at the loader's working size: sin(angle), cos(angle), "
                       "magnitude (px); previous frame -> this one (frame 0: frame 0 -> frame 1)",
        "channels": list(FLOW_CHANNELS),
        "size": [int(size[0]), int(size[1])],
        "farneback": dict(I.FARNEBACK),
        "cache_version": FLOW_CACHE_VERSION,
    }


def cached_flow(trial: Any, size: tuple[int, int]) -> Any | None:
    """The trial's ``cache/flow`` if it was made at ``size`` with the current parameters, else None.

    Args:
        trial: a :class:`~uwlpd.store.Trial` (or anything with ``arrays`` and ``len``).
        size: (width, height) the loader works at.
    """
    array = trial.arrays.get(FLOW_CACHE)
    if array is None:
        return None
    attrs = dict(getattr(array, "attrs", {}) or {})
    expected = flow_cache_attrs(size)
    same = all(attrs.get(k) == expected[k] for k in ("size", "farneback", "cache_version"))
    shape_ok = tuple(array.shape) == (len(trial), int(size[1]), int(size[0]), 3)
    return array if same and shape_ok else None


def flow_from_gray(gray: np.ndarray, first: int, index: int, frames: int) -> np.ndarray:
    """Flow channels (3, H, W) float32 of trial frame ``index``, from gray frames starting at ``first``.

    Args:
        gray: (n, H, W) uint8, trial frames ``first .. first + n - 1``; they must include
            ``index`` and its flow partner (:func:`~uwlpd.loaders.inputs.flow_partner`).
        first: trial frame of ``gray[0]``.
        index: the trial frame wanted.
        frames: frames in the trial.
    """
    partner = I.flow_partner(index, frames)
    if partner == index:
        return I.flow_channels(np.zeros((*gray.shape[1:], 2), np.float32))
    a, b = sorted((partner, index))
    return I.flow_channels(I.farneback_flow(gray[a - first], gray[b - first]))


def partner_range(start: int, stop: int, frames: int) -> tuple[int, int]:
    """First and last trial frame needed for the flow of frames ``start .. stop - 1``."""
    ends = [I.flow_partner(i, frames) for i in (start, stop - 1)]
    return min(start, *ends), max(stop - 1, *ends)


def compute_flow(color: Any, start: int, stop: int, size: tuple[int, int]) -> np.ndarray:
    """Flow of frames ``start .. stop - 1`` of a color sequence, as ``cache/flow`` stores it.

    Args:
        color: (T, H0, W0, 3) uint8 array (or lazy array) of the whole trial.
        start, stop: frame range.
        size: (width, height) to resize to first.

    Returns:
        (stop - start, height, width, 3) float16.
    """
    frames = len(color)
    first, last = partner_range(start, stop, frames)
    gray = np.stack([I.to_gray(I.resize_image(c, size)) for c in color[first:last + 1]])
    flows = [flow_from_gray(gray, first, i, frames).transpose(1, 2, 0) for i in range(start, stop)]
    return np.stack(flows).astype(np.float16)


class FlowSource:
    """``cache/flow`` of a trial, computed block by block as the dataset writer reads it.

    Args:
        color: the trial's color array (T, H0, W0, 3) uint8.
        size: (width, height) of the flow.
    """

    dtype = np.dtype(np.float16)

    def __init__(self, color: Any, size: tuple[int, int]) -> None:
        self.color = color
        self.size = (int(size[0]), int(size[1]))
        self.shape = (len(color), self.size[1], self.size[0], 3)

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, key: slice) -> np.ndarray:
        start, stop, step = key.indices(self.shape[0])
        if step != 1:
            raise IndexError("FlowSource reads contiguous frame ranges only")
        if stop <= start:
            return np.zeros((0, *self.shape[1:]), np.float16)
        return compute_flow(self.color, start, stop, self.size)


def precompute_flow(
    dataset: str | os.PathLike[str], trials: Sequence[str] | None = None, *, query: str | None = None,
    size: tuple[int, int] = I.FULL_SIZE, overwrite: bool = False,
    progress: Progress | None = None, wait_s: float = 0.0,
) -> list[str]:
    """Write ``cache/flow`` into every selected trial that lacks a current one.

    Only the flow is written: :meth:`~uwlpd.store.DatasetWriter.add_derived` adds it to the
    committed trial (or replaces the old one) atomically, leaving its other arrays as they are.

    Args:
        dataset: path or URL of the dataset.
        trials, query: the selection (:func:`~uwlpd.loaders.selection.select_trials`; resolve a
            release split to trial ids first).
        size: (width, height) the loaders will work at.
        overwrite: recompute a flow that is already current.
        progress: gets a ``"flow"`` task in trials (``total``: the trials selected), each event
            naming the trial just done, ``info["written"]`` false where its flow was already current.
        wait_s: how long to wait for another writer of the dataset (its lock is held throughout), s.

    Returns:
        The ids of the trials written.
    """
    written: list[str] = []
    with DatasetWriter.open(dataset, wait_s=wait_s) as writer, open_dataset(dataset) as ds:
        selected = select_trials(ds, trials, query)
        counter = ProgressTask(progress, "flow", len(selected), "trial")
        for trial_id in selected:
            trial = ds.trial(trial_id)
            stale = overwrite or cached_flow(trial, size) is None
            if stale:
                writer.add_derived(trial_id, FLOW_CACHE, FlowSource(trial.color, size), attrs=flow_cache_attrs(size))
                written.append(trial_id)
            counter.advance(item=trial_id, written=stale)
    return written
