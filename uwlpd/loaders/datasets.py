"""PyTorch datasets over a uwlpd dataset: single frames and fixed-length sequences.

Both take a dataset (path, URL or an open :class:`~uwlpd.store.Dataset`), a selection (trial ids
and/or a query) and :class:`LoaderParams`. They hold only the dataset's URL and an index of
``(trial, frame)``; each process opens the dataset itself on first use, so they work with
``DataLoader(num_workers > 0)`` under fork and spawn alike (open file handles are never pickled).

Samples are dicts: ``input`` float32 (C, H, W) — a pair of tensors for late fusion —, ``target``
int64 (H, W) 0/1, ``trial`` (str) and ``frame`` (int). Sequences add a leading T axis to
``input`` and ``target``, and ``frame`` is the first frame of the window.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Literal, Protocol

import numpy as np
from pydantic import ConfigDict, Field, field_validator, model_validator

from uwlpd.errors import LoaderError, require
from uwlpd.loaders import inputs as I
from uwlpd.loaders.flowcache import cached_flow, flow_from_gray, partner_range
from uwlpd.loaders.selection import select_trials
from uwlpd.meta.base import ParamsModel
from uwlpd.store.dataset import Dataset, Trial, open_dataset

require("torch", "models")
import torch  # noqa: E402
from torch.utils.data import Dataset as TorchDataset  # noqa: E402

TARGETS = {"liquid": "labels/liquid", "liquid_all": "labels/liquid_all"}
"""Target name -> label array: visible liquid (detection), all liquid (tracking; sim only)."""


class LoaderParams(ParamsModel):
    """What a loader produces.

    Attributes:
        inputs: ``rgb``, ``gray``, ``flow``, ``rgb+flow``, ``gray+flow`` or ``objects``
            (one-hot visible objects, simulated data).
        fusion: ``early`` (two images' channels concatenated) or ``late`` (a pair of tensors).
        target: ``liquid`` (visible) or ``liquid_all`` (incl. occluded; simulated data).
        size: (width, height) frames are resized to before anything else; labels nearest.
        crop_px: side of a square crop around liquid (pre-training), or None for full frames.
        seed: seed of the crops; a sample's crop depends only on (seed, epoch, index).
        flow_cache: ``auto`` reads a trial's ``cache/flow`` when it matches ``size`` (see
            :mod:`uwlpd.loaders.flowcache`) and computes flow otherwise; ``require`` refuses a
            trial without a matching cache; ``ignore`` always computes.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    what: ClassVar[str] = "loader parameters"

    inputs: str = "rgb"
    fusion: Literal["early", "late"] = "early"
    target: Literal["liquid", "liquid_all"] = "liquid"
    size: tuple[int, int] = Field(default=I.FULL_SIZE)
    crop_px: int | None = Field(default=None, gt=0)
    seed: int = 0
    flow_cache: Literal["auto", "require", "ignore"] = "auto"

    @field_validator("inputs")
    @classmethod
    def _known_inputs(cls, value: str) -> str:
        if value not in I.INPUT_KINDS:
            raise ValueError(f"unknown inputs {value!r}; known: {', '.join(I.INPUT_KINDS)}")
        return value

    @model_validator(mode="after")
    def _fusable(self) -> LoaderParams:
        if self.fusion == "late" and len(I.INPUT_KINDS[self.inputs]) != 2:
            raise ValueError(f"late fusion needs two inputs (rgb+flow, gray+flow), not {self.inputs!r}")
        return self


def _params(params: LoaderParams | None, overrides: dict[str, Any]) -> LoaderParams:
    base = params or LoaderParams()
    return LoaderParams.model_validate({**base.model_dump(), **overrides})


class _DatasetHandle:
    """A dataset URL that opens itself once per process; pickles as the URL only."""

    def __init__(self, dataset: str | os.PathLike[str] | Dataset) -> None:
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

    def __getstate__(self) -> dict[str, Any]:
        return {"url": self.url, "_ds": None, "_pid": None, "_trials": {}}


class TrialLike(Protocol):
    """What :func:`read_window` reads: a :class:`~uwlpd.store.Trial`, or arrays in memory with
    the same names (``color`` (T, H, W, 3) uint8, ``labels/liquid`` (T, H, W) uint8, ...)."""

    id: str

    @property
    def arrays(self) -> Mapping[str, Any]: ...

    @property
    def color(self) -> Any: ...

    def __getitem__(self, name: str) -> Any: ...

    def __len__(self) -> int: ...


def read_window(trial: TrialLike, start: int, stop: int, params: LoaderParams) -> dict[str, Any]:
    """Frames ``start..stop-1`` of a trial as network arrays, before any crop.

    Flow comes from the trial's ``cache/flow`` when it matches (``params.flow_cache``), else it
    is computed from the window's frames and their flow partners.

    Args:
        trial: an open trial (or anything :class:`TrialLike`).
        start, stop: frame range, 0 <= start < stop <= len(trial).
        params: loader parameters.

    Returns:
        ``images``: list (one per image kind of ``params.inputs``) of (n, C, H, W) float32;
        ``target``: (n, H, W) uint8; (H, W) is ``params.size`` reversed.

    Raises:
        LoaderError: the trial lacks the target's labels, or a required flow cache.
    """
    kinds = I.INPUT_KINDS[params.inputs]
    label_name = TARGETS[params.target]
    if label_name not in trial.arrays:
        raise LoaderError(f"trial {trial.id!r} has no {label_name!r} (target {params.target!r} needs it)")
    cache = _flow_cache(trial, params) if "flow" in kinds else None
    compute_flow = "flow" in kinds and cache is None
    first, last = partner_range(start, stop, len(trial)) if compute_flow else (start, stop - 1)
    color_needed = compute_flow or any(k in ("rgb", "gray") for k in kinds)
    color = [I.resize_image(f, params.size) for f in trial.color[first:last + 1]] if color_needed else []
    gray = np.stack([I.to_gray(c) for c in color]) if compute_flow or "gray" in kinds else None
    images: list[np.ndarray] = []
    for kind in kinds:
        if kind == "rgb":
            images.append(np.stack([I.image_channels(c) for c in color[start - first:stop - first]]))
        elif kind == "gray":
            assert gray is not None
            images.append(np.stack([I.image_channels(g) for g in gray[start - first:stop - first]]))
        elif kind == "flow" and cache is not None:
            images.append(np.ascontiguousarray(cache[start:stop].astype(np.float32).transpose(0, 3, 1, 2)))
        elif kind == "flow":
            assert gray is not None
            images.append(np.stack([flow_from_gray(gray, first, i, len(trial)) for i in range(start, stop)]))
        else:
            objects = trial["labels/objects"][start:stop]
            images.append(np.stack([I.one_hot_objects(I.resize_labels(o, params.size)) for o in objects]))
    labels = trial[label_name][start:stop]
    target = np.stack([I.resize_labels(y, params.size) for y in labels])
    return {"images": images, "target": target}


def _flow_cache(trial: TrialLike, params: LoaderParams) -> Any | None:
    if params.flow_cache == "ignore":
        return None
    cache = cached_flow(trial, params.size)
    if cache is None and params.flow_cache == "require":
        w, h = params.size
        raise LoaderError(f"trial {trial.id!r} has no cache/flow at {w}x{h}; make it with "
                          f"`uwlpd precompute flow DATASET --size {w}x{h}`")
    return cache


def to_sample(window: dict[str, Any], params: LoaderParams, rng: np.random.Generator) -> dict[str, Any]:
    """Crop (if asked) and fuse a window from :func:`read_window` into tensors.

    Returns:
        ``input`` (n, C, H, W) float32 tensor, or a pair for late fusion; ``target`` (n, H, W) int64.
    """
    images: list[np.ndarray] = window["images"]
    target: np.ndarray = window["target"]
    if params.crop_px is not None:
        top, left = I.crop_window(target.max(axis=0), params.crop_px, rng)
        rows, cols = slice(top, top + params.crop_px), slice(left, left + params.crop_px)
        images = [im[..., rows, cols] for im in images]
        target = target[:, rows, cols]
    tensors = [torch.from_numpy(np.ascontiguousarray(im)) for im in images]
    fused: torch.Tensor | tuple[torch.Tensor, ...]
    fused = tuple(tensors) if params.fusion == "late" and len(tensors) == 2 else torch.cat(tensors, dim=1)
    return {"input": fused, "target": torch.from_numpy(target.astype(np.int64))}


class _WindowDataset(TorchDataset[dict[str, Any]]):
    """Shared machinery: an index of (trial, first frame), windows of ``length`` frames."""

    def __init__(self, dataset: str | os.PathLike[str] | Dataset, trials: Sequence[str] | None,
                 query: str | None, split: str | None, params: LoaderParams, length: int,
                 stride: int) -> None:
        self.params = params
        self.length = length
        self.epoch = 0
        self._handle = _DatasetHandle(dataset)
        ds = self._handle.dataset()
        self.trial_ids = select_trials(ds, trials, query, split)
        self.index: list[tuple[str, int]] = []
        for trial_id in self.trial_ids:
            frames = len(self._handle.trial(trial_id))
            self.index.extend((trial_id, s) for s in range(0, frames - length + 1, stride))
        if not self.index:
            raise LoaderError(
                f"no samples: {len(self.trial_ids)} trial(s) selected from {ds.url}, none with "
                f"at least {length} frame(s)"
            )

    def set_epoch(self, epoch: int) -> None:
        """Draw different (still reproducible) crops for another epoch."""
        self.epoch = epoch

    def __len__(self) -> int:
        return len(self.index)

    def _window(self, item: int) -> dict[str, Any]:
        if not 0 <= item < len(self.index):
            raise IndexError(item)
        trial_id, start = self.index[item]
        window = read_window(self._handle.trial(trial_id), start, start + self.length, self.params)
        rng = np.random.default_rng([self.params.seed, self.epoch, item])
        sample = to_sample(window, self.params, rng)
        sample.update(trial=trial_id, frame=start)
        return sample


class FrameDataset(_WindowDataset):
    """Single frames (for FCNs).

    Args:
        dataset: path, URL or open dataset.
        trials: trial ids to use (default all).
        query: keep only trials matching this query (DESIGN.md query language).
        split: keep only trials of this split of the dataset's release
            (:func:`uwlpd.release.splits.split_trial_ids`).
        params: :class:`LoaderParams`; keyword arguments override its fields.

    Example:
        ``FrameDataset("ds.zarr", query='target != "gold_mug"', inputs="gray+flow", crop_px=160)``
        gives ``input`` (4, 160, 160) float32 and ``target`` (160, 160) int64.
    """

    def __init__(self, dataset: str | os.PathLike[str] | Dataset, trials: Sequence[str] | None = None, *,
                 query: str | None = None, split: str | None = None, params: LoaderParams | None = None,
                 **overrides: Any) -> None:
        super().__init__(dataset, trials, query, split, _params(params, overrides), 1, 1)

    def __getitem__(self, item: int) -> dict[str, Any]:
        sample = self._window(item)
        x = sample["input"]
        sample["input"] = tuple(t[0] for t in x) if isinstance(x, tuple) else x[0]
        sample["target"] = sample["target"][0]
        return sample


class SequenceDataset(_WindowDataset):
    """Windows of ``window`` consecutive frames (for MF-FCN and LSTM-FCN).

    Windows start every ``stride`` frames (default ``window``: no overlap); trials shorter than a
    window give none. A crop is one window for the whole sequence, around the liquid of any frame.

    Args:
        dataset, trials, query, split, params, overrides: as for :class:`FrameDataset`.
        window: frames per sample (the paper: 32).
        stride: frames between window starts.
    """

    def __init__(self, dataset: str | os.PathLike[str] | Dataset, trials: Sequence[str] | None = None, *,
                 query: str | None = None, split: str | None = None, window: int = 32,
                 stride: int | None = None, params: LoaderParams | None = None, **overrides: Any) -> None:
        if window < 1 or (stride is not None and stride < 1):
            raise LoaderError(f"window and stride must be >= 1, got {window} and {stride}")
        super().__init__(dataset, trials, query, split, _params(params, overrides), window,
                         stride or window)

    def __getitem__(self, item: int) -> dict[str, Any]:
        return self._window(item)
