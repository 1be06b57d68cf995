"""PyTorch datasets over a uwlpd dataset: frames and fixed-length windows of named fields.

:class:`FieldDataset` (one frame per sample) and :class:`FieldSequenceDataset` (windows of
consecutive frames) serve dicts of the fields you pick (:data:`uwlpd.loaders.fields.FIELDS`:
``color``, ``depth`` in metres, ``thermal`` in kelvin, ``liquid``, ``valid``, ``time``, ``K``,
...), plus ``trial`` (str) and ``frame`` (int, the first frame of a window), as numpy arrays
(``DataLoader``'s default collate stacks them into tensors), then through an optional
``transform`` (:mod:`uwlpd.loaders.transforms`).

:class:`FrameDataset` and :class:`SequenceDataset` are the paper's inputs on top of them
(:class:`LoaderParams`): ``input`` float32 (C, H, W) — a pair of tensors for late fusion —,
``label`` int64 (H, W) 0/1, ``trial`` and ``frame``; sequences add a leading T axis to ``input``
and ``label``; with ``ignore_invalid`` the samples also carry ``valid`` uint8 (H, W).

Each dataset holds only the dataset's URL and an index of ``(trial, frame)``; each process opens
the dataset itself on first use, so they work with ``DataLoader(num_workers > 0)`` under fork and
spawn alike (open file handles are never pickled).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from uwlpd.errors import LoaderError, require
from uwlpd.loaders.fields import PER_SAMPLE, FlowCachePolicy, check_fields, read_fields, trial_problems
from uwlpd.loaders.params import LABELS, LoaderParams
from uwlpd.loaders.selection import select_trials
from uwlpd.loaders.transforms import Transform
from uwlpd.meta.geometry import ThermalMap
from uwlpd.store.dataset import Dataset, Trial, open_dataset

require("torch", "models")
from torch.utils.data import Dataset as TorchDataset  # noqa: E402

DatasetLike = str | os.PathLike[str] | Dataset


def _params(params: LoaderParams | None, overrides: dict[str, Any]) -> LoaderParams:
    base = params or LoaderParams()
    return LoaderParams.model_validate({**base.model_dump(), **overrides})


class _DatasetHandle:
    """A dataset URL that opens itself once per process; pickles as the URL only."""

    def __init__(self, dataset: DatasetLike) -> None:
        self._ds: Dataset | None = dataset if isinstance(dataset, Dataset) else None
        self._pid: int | None = os.getpid() if isinstance(dataset, Dataset) else None
        self.url = dataset.url if isinstance(dataset, Dataset) else os.fspath(dataset)
        self._trials: dict[str, Trial] = {}

    def dataset(self) -> Dataset:
        if self._ds is None or self._pid != os.getpid():
            self._ds, self._pid, self._trials = open_dataset(self.url), os.getpid(), {}
        return self._ds

    def trial(self, trial_id: str) -> Trial:
        if self._pid != os.getpid() or trial_id not in self._trials:
            ds = self.dataset()
            self._trials[trial_id] = ds.trial(trial_id)
        return self._trials[trial_id]

    def thermal_map(self, trial: Trial) -> ThermalMap | None:
        """The map of the trial's calibration, or None when the dataset does not hold it."""
        ds, calibration_id = self.dataset(), trial.meta.calibration_id
        return ds.calibrations[calibration_id].map if calibration_id in ds.calibration_ids else None

    def __getstate__(self) -> dict[str, Any]:
        return {"url": self.url, "_ds": None, "_pid": None, "_trials": {}}


class _WindowDataset(TorchDataset[dict[str, Any]]):
    """Shared machinery: an index of (trial, first frame), windows of ``length`` frames."""

    def __init__(self, dataset: DatasetLike, trials: Sequence[str] | None, query: str | None,
                 fields: Sequence[str], transform: Transform | None, seed: int,
                 flow_size: tuple[int, int] | None, flow_cache: FlowCachePolicy, length: int,
                 stride: int) -> None:
        self.fields = check_fields(fields)
        self.transform, self.seed = transform, seed
        self.flow_size, self.flow_cache = flow_size, flow_cache
        self.length = length
        self.epoch = 0
        self._handle = _DatasetHandle(dataset)
        ds = self._handle.dataset()
        self.trial_ids = select_trials(ds, trials, query)
        self.index: list[tuple[str, int]] = []
        problems: list[str] = []
        for trial_id in self.trial_ids:
            trial = self._handle.trial(trial_id)
            problems += [f"trial {trial_id!r}: {p}"
                         for p in trial_problems(trial, self.fields, self._handle.thermal_map(trial))]
            self.index.extend((trial_id, s) for s in range(0, len(trial) - length + 1, stride))
        if problems:
            raise LoaderError("the selected trials cannot give the fields asked for:\n  " + "\n  ".join(problems))
        if not self.index:
            raise LoaderError(
                f"no samples: {len(self.trial_ids)} trial(s) selected from {ds.url}, none with "
                f"at least {length} frame(s)"
            )

    def set_epoch(self, epoch: int) -> None:
        """Draw different (still reproducible) random transforms (crops) for another epoch."""
        self.epoch = epoch

    def __len__(self) -> int:
        return len(self.index)

    def _read(self, item: int) -> dict[str, Any]:
        if not 0 <= item < len(self.index):
            raise IndexError(item)
        trial_id, start = self.index[item]
        trial = self._handle.trial(trial_id)
        thermal_map = self._handle.thermal_map(trial) if "thermal" in self.fields else None
        sample: dict[str, Any] = read_fields(trial, start, start + self.length, self.fields,
                                             thermal_map=thermal_map, flow_size=self.flow_size,
                                             flow_cache=self.flow_cache)
        return sample

    def _finish(self, item: int, sample: dict[str, Any]) -> dict[str, Any]:
        trial_id, start = self.index[item]
        sample.update(trial=trial_id, frame=start)
        if self.transform is None:
            return sample
        return self.transform(sample, np.random.default_rng([self.seed, self.epoch, item]))


class FieldDataset(_WindowDataset):
    """Single frames as dicts of named fields.

    Args:
        dataset: path, URL or open dataset.
        trials: trial ids to use (default all). A release split is resolved to ids first
            (:func:`uwlpd.release.splits.split_trial_ids`).
        query: keep only trials matching this query (DESIGN.md query language).
        fields: names from :data:`~uwlpd.loaders.fields.FIELDS`; every selected trial must have
            them (else :class:`~uwlpd.errors.LoaderError` naming each trial and what it lacks).
        transform: ``transform(sample, rng) -> sample`` applied last
            (:mod:`uwlpd.loaders.transforms`), ``rng`` seeded from (seed, epoch, index).
        seed: seed of the transforms' random draws.
        flow_size: (width, height) the ``flow`` field is computed at (default the color's size).
        flow_cache: ``auto``, ``require`` or ``ignore`` the trials' ``cache/flow``.

    Example:
        ``FieldDataset("ds.zarr", fields=["color", "depth", "thermal", "liquid", "valid", "time"])[0]``
        gives ``color`` (H, W, 3) uint8, ``depth`` (H, W) float32 m, ``thermal`` (H, W) float32 K,
        ``liquid`` and ``valid`` (H, W) uint8, ``time`` int64 ns, ``trial`` and ``frame``.
    """

    def __init__(self, dataset: DatasetLike, trials: Sequence[str] | None = None, *, query: str | None = None,
                 fields: Sequence[str] = ("color", "liquid"), transform: Transform | None = None, seed: int = 0,
                 flow_size: tuple[int, int] | None = None, flow_cache: FlowCachePolicy = "auto") -> None:
        super().__init__(dataset, trials, query, fields, transform, seed, flow_size, flow_cache, 1, 1)

    def __getitem__(self, item: int) -> dict[str, Any]:
        window = self._read(item)
        return self._finish(item, {k: (v if k in PER_SAMPLE else v[0]) for k, v in window.items()})


class FieldSequenceDataset(_WindowDataset):
    """Windows of ``window`` consecutive frames as dicts of named fields, each with a leading T axis
    (``K`` has none: one camera per trial).

    Windows start every ``stride`` frames (default ``window``: no overlap); trials shorter than a
    window give none.

    Args:
        dataset, trials, query, fields, transform, seed, flow_size, flow_cache: as for
            :class:`FieldDataset`.
        window: frames per sample.
        stride: frames between window starts.
    """

    def __init__(self, dataset: DatasetLike, trials: Sequence[str] | None = None, *, query: str | None = None,
                 fields: Sequence[str] = ("color", "liquid"), window: int = 32, stride: int | None = None,
                 transform: Transform | None = None, seed: int = 0, flow_size: tuple[int, int] | None = None,
                 flow_cache: FlowCachePolicy = "auto") -> None:
        if window < 1 or (stride is not None and stride < 1):
            raise LoaderError(f"window and stride must be >= 1, got {window} and {stride}")
        super().__init__(dataset, trials, query, fields, transform, seed, flow_size, flow_cache, window,
                         stride or window)

    def __getitem__(self, item: int) -> dict[str, Any]:
        return self._finish(item, self._read(item))


class FrameDataset(FieldDataset):
    """The paper's single-frame inputs (for FCNs): :class:`FieldDataset` with :class:`LoaderParams`'
    fields and transform.

    Args:
        dataset, trials, query: as for :class:`FieldDataset`.
        params: :class:`LoaderParams`; keyword arguments override its fields.

    Example:
        ``FrameDataset("ds.zarr", query='target != "gold_mug"', inputs="gray+flow", crop_px=160)``
        gives ``input`` (4, 160, 160) float32 and ``label`` (160, 160) int64.
    """

    def __init__(self, dataset: DatasetLike, trials: Sequence[str] | None = None, *, query: str | None = None,
                 params: LoaderParams | None = None, **overrides: Any) -> None:
        self.params = p = _params(params, overrides)
        super().__init__(dataset, trials, query=query, fields=p.fields, transform=p.transform(), seed=p.seed,
                         flow_size=p.size, flow_cache=p.flow_cache)


class SequenceDataset(FieldSequenceDataset):
    """The paper's windows of ``window`` consecutive frames (for MF-FCN and LSTM-FCN).

    A crop is one window for the whole sequence, around the liquid of any frame.

    Args:
        dataset, trials, query, params, overrides: as for :class:`FrameDataset`.
        window: frames per sample (the paper: 32).
        stride: frames between window starts (default ``window``).
    """

    def __init__(self, dataset: DatasetLike, trials: Sequence[str] | None = None, *, query: str | None = None,
                 window: int = 32, stride: int | None = None, params: LoaderParams | None = None,
                 **overrides: Any) -> None:
        self.params = p = _params(params, overrides)
        super().__init__(dataset, trials, query=query, fields=p.fields, window=window, stride=stride,
                         transform=p.transform(), seed=p.seed, flow_size=p.size, flow_cache=p.flow_cache)


def paper_window(trial: Any, start: int, stop: int, params: LoaderParams) -> dict[str, Any]:
    """Frames ``start .. stop - 1`` of a trial as the paper's network input (no crop).

    Returns:
        ``input`` (n, C, H, W) float32 tensor, or a pair for late fusion; ``label`` (n, H, W)
        int64 tensor; (H, W) is ``params.size`` reversed.

    Raises:
        LoaderError: the trial lacks the label, or a required flow cache.
    """
    fields = read_fields(trial, start, stop, params.fields, flow_size=params.size, flow_cache=params.flow_cache)
    full = params.model_copy(update={"crop_px": None})
    out: dict[str, Any] = full.transform()(dict(fields), np.random.default_rng(0))
    return out


__all__ = ["LABELS", "FieldDataset", "FieldSequenceDataset", "FrameDataset", "LoaderParams", "SequenceDataset",
           "paper_window"]
