"""The frame index (format 1.4): one row of figures per frame, computed where a trial is committed.

Each trial holds ``frame_index`` (T, 8) int64, the columns of
:data:`~uwlpd.store.layout.FRAME_INDEX_COLUMNS`, written by :class:`~uwlpd.store.DatasetWriter`
together with the trial's other arrays (so its commit record lists it). Per frame ``i``:

- ``time_ns``: the frame's color-clock stamp (``time_ns[i]``), ns since the Unix epoch;
- ``liquid_px``: pixels of ``labels/liquid[i]`` that are set;
- ``valid_px``: pixels of ``labels/valid[i]`` that are set (-1: the trial has no
  ``labels/valid``, as simulated trials, which have no thermal camera);
- ``onset``: 1 when ``i`` >= the trial's liquid onset, 0 before it and in trials without one. The
  onset is the one given in the metadata (``onset_frame``), else the one found when labelling
  (``quality.onset_frame``), else the first frame with a liquid pixel;
- ``depth_residual_ns``, ``thermal_residual_ns``: |t_depth - t_color| and |t_thermal - t_color| of
  the depth and thermal frames synchronised to frame ``i``, ns (-1: not recorded; the sync step
  hands them over as ``sync/depth_residual_ns`` and ``sync/thermal_residual_ns``);
- ``dropped_before``, ``dropped_after``: 1 when the gap between this frame's stamp and the
  previous (next) one is larger than 1.5x the trial's median frame interval: a color frame is
  missing there, dropped by the camera or left out by the sync.

A trial written before format 1.4 has no ``frame_index``; :func:`trial_frame_index` computes it
from the trial's labels (without residuals, which only the sync step knows).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from uwlpd.errors import LayoutError
from uwlpd.meta.trial import RobotTrialMeta, SimTrialMeta
from uwlpd.store import layout

AnyMeta = RobotTrialMeta | SimTrialMeta

SYNC_DEPTH_RESIDUAL = "sync/depth_residual_ns"
SYNC_THERMAL_RESIDUAL = "sync/thermal_residual_ns"
SYNC_INPUTS = {SYNC_DEPTH_RESIDUAL: "depth_residual_ns", SYNC_THERMAL_RESIDUAL: "thermal_residual_ns"}
"""Inputs of the writer that go into the frame index and are not stored as arrays of their own:
(T,) int64 per-frame sync residuals, ns, under these names in the arrays given to ``add_trial``."""

DROPPED_GAP_FACTOR = 1.5
"""A gap in the color stamps larger than this many median frame intervals marks a dropped frame."""

NULL = layout.FRAME_INDEX_NULL
COLUMN = {name: i for i, name in enumerate(layout.FRAME_INDEX_COLUMNS)}


def with_frame_index(meta: AnyMeta, arrays: Mapping[str, Any]) -> dict[str, Any]:
    """The arrays to commit for a trial: ``arrays`` without the sync inputs, with its frame index.

    The index is computed from ``time_ns``, ``labels/liquid``, ``labels/valid`` and the sync
    inputs (:data:`SYNC_INPUTS`); a given ``frame_index`` (a trial copied from another dataset)
    passes on only its residuals, which cannot be recomputed. Where ``time_ns`` or
    ``labels/liquid`` is missing or misshapen no index is added: the layout check names the problem.

    Raises:
        LayoutError: a sync input is not (T,) integers.
    """
    out = {name: a for name, a in arrays.items() if name not in SYNC_INPUTS}
    time_ns, liquid = arrays.get("time_ns"), arrays.get("labels/liquid")
    if time_ns is None or liquid is None or not (_shape_ok(time_ns, 1) and _shape_ok(liquid, 3)):
        return out
    frames = int(time_ns.shape[0])
    if int(liquid.shape[0]) != frames:
        return out
    residuals = _given_residuals(meta.trial_id, arrays, frames)
    out[layout.FRAME_INDEX] = frame_index(meta, out, residuals)
    return out


def _shape_ok(array: Any, ndim: int) -> bool:
    return hasattr(array, "shape") and len(array.shape) == ndim


def _given_residuals(trial_id: str, arrays: Mapping[str, Any], frames: int) -> dict[str, np.ndarray]:
    residuals: dict[str, np.ndarray] = {}
    stored = arrays.get(layout.FRAME_INDEX)
    if stored is not None and tuple(stored.shape) == (frames, len(COLUMN)):
        values = np.asarray(stored[...], dtype=np.int64)
        residuals = {c: values[:, COLUMN[c]] for c in SYNC_INPUTS.values()}
    for name, column in SYNC_INPUTS.items():
        if name not in arrays:
            continue
        given = np.asarray(arrays[name][...])
        if given.shape != (frames,) or given.dtype.kind not in "iu":
            raise LayoutError(f"trial {trial_id!r}: {name} must be ({frames},) integers (ns, one per frame), "
                              f"it is {given.dtype} {given.shape}")
        residuals[column] = given.astype(np.int64)
    return residuals


def frame_index(meta: AnyMeta, arrays: Mapping[str, Any],
                residuals: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
    """The frame index of one trial.

    Args:
        meta: the trial's metadata (its onset).
        arrays: ``time_ns`` (T,) int64, ``labels/liquid`` (T, H, W) uint8 and, if the trial has it,
            ``labels/valid``; numpy arrays or anything sliceable, read ``SHARD_FRAMES`` frames at a time.
        residuals: ``depth_residual_ns`` and/or ``thermal_residual_ns``, (T,) int64 ns.

    Returns:
        (T, 8) int64, the columns of :data:`~uwlpd.store.layout.FRAME_INDEX_COLUMNS`.
    """
    time_ns = np.asarray(arrays["time_ns"][...], dtype=np.int64)
    out = np.full((len(time_ns), len(COLUMN)), NULL, dtype=np.int64)
    out[:, COLUMN["time_ns"]] = time_ns
    liquid_px = pixel_counts(arrays["labels/liquid"])
    out[:, COLUMN["liquid_px"]] = liquid_px
    if "labels/valid" in arrays:
        out[:, COLUMN["valid_px"]] = pixel_counts(arrays["labels/valid"])
    onset = onset_frame(meta, liquid_px)
    out[:, COLUMN["onset"]] = np.arange(len(time_ns)) >= onset if onset is not None else 0
    for name, values in (residuals or {}).items():
        out[:, COLUMN[name]] = values
    before, after = dropped_neighbours(time_ns)
    out[:, COLUMN["dropped_before"]] = before
    out[:, COLUMN["dropped_after"]] = after
    return out


def pixel_counts(labels: Any) -> np.ndarray:
    """(T,) int64: the set pixels of each frame of a (T, H, W) mask, read in blocks of frames."""
    frames = int(labels.shape[0])
    out = np.zeros(frames, dtype=np.int64)
    for start in range(0, frames, layout.SHARD_FRAMES):
        block = np.asarray(labels[start:start + layout.SHARD_FRAMES])
        # one call per frame: count_nonzero with an axis converts to bool and sums, ~9x slower
        out[start:start + len(block)] = [np.count_nonzero(frame) for frame in block]
    return out


def onset_frame(meta: AnyMeta, liquid_px: np.ndarray) -> int | None:
    """The trial's liquid onset: given (``onset_frame``), found when labelling
    (``quality.onset_frame``), else the first frame with liquid; ``None`` when there is none."""
    if meta.onset_frame is not None:
        return meta.onset_frame
    if meta.quality is not None and meta.quality.onset_frame is not None:
        return meta.quality.onset_frame
    wet = np.flatnonzero(liquid_px > 0)
    return int(wet[0]) if wet.size else None


def dropped_neighbours(time_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T,) bool each: a gap larger than :data:`DROPPED_GAP_FACTOR` median intervals before / after
    each frame. Trials of fewer than 2 frames have none.

    >>> [a.tolist() for a in dropped_neighbours(np.array([0, 10, 20, 40, 50]))]
    [[False, False, False, True, False], [False, False, True, False, False]]
    """
    frames = len(time_ns)
    before, after = np.zeros(frames, dtype=bool), np.zeros(frames, dtype=bool)
    if frames < 2:
        return before, after
    gaps = np.diff(time_ns)
    large = gaps > DROPPED_GAP_FACTOR * float(np.median(gaps))
    before[1:], after[:-1] = large, large
    return before, after


def trial_frame_index(meta: AnyMeta, arrays: Mapping[str, Any]) -> tuple[np.ndarray, bool]:
    """A stored trial's frame index and whether it was stored (else computed from its labels).

    Args:
        meta: the trial's metadata.
        arrays: its arrays by name (handles or :class:`~uwlpd.store.dataset.LazyArray`).

    Raises:
        LayoutError: the stored index does not have one row of 8 columns per frame.
    """
    stored = arrays.get(layout.FRAME_INDEX)
    if stored is None:
        return frame_index(meta, arrays), False
    frames = int(arrays["time_ns"].shape[0])
    if tuple(stored.shape) != (frames, len(COLUMN)):
        raise LayoutError(f"trial {meta.trial_id!r}: {layout.FRAME_INDEX} has shape {tuple(stored.shape)}, "
                          f"expected ({frames}, {len(COLUMN)})")
    return np.asarray(stored[...], dtype=np.int64), True


def index_problems(meta: AnyMeta, arrays: Mapping[str, Any], *, deep: bool = False) -> list[str]:
    """How a trial's stored frame index disagrees with its arrays (``validate``): its columns
    attribute and its stamps; with ``deep`` also every column computed from the labels."""
    stored = arrays.get(layout.FRAME_INDEX)
    if stored is None:
        return []
    where = f"trial {meta.trial_id!r}: {layout.FRAME_INDEX}"
    columns = stored.attrs.get("columns")
    if columns != list(layout.FRAME_INDEX_COLUMNS):
        return [f"{where}: its columns attribute is {columns!r}, expected {list(layout.FRAME_INDEX_COLUMNS)}"]
    values, _ = trial_frame_index(meta, arrays)
    time_ns = np.asarray(arrays["time_ns"][...], dtype=np.int64)
    if not np.array_equal(values[:, COLUMN["time_ns"]], time_ns):
        return [f"{where}: its time_ns column differs from the trial's time_ns"]
    if not deep:
        return []
    expected = frame_index(meta, arrays)
    residual = [COLUMN[c] for c in SYNC_INPUTS.values()]
    differ = [name for i, name in enumerate(layout.FRAME_INDEX_COLUMNS)
              if i not in residual and not np.array_equal(values[:, i], expected[:, i])]
    return [f"{where}: column(s) {', '.join(differ)} differ from the trial's labels and stamps; re-write the "
            "trial"] if differ else []
