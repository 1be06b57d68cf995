"""What a training step sees: the loader of each phase, a resumable sample order, one step.

Sample order: within a phase, step ``s`` takes the ``s % E``-th batch of epoch ``s // E``
(``E = max(1, n // batch)`` batches an epoch, the rest of an epoch's samples unused), and epoch
``e`` is the permutation drawn from ``(seed, phase, e)``. So the samples of a step depend only
on the step number: a resumed run draws exactly what the uninterrupted run would have, without
saving any loader state. A crop depends on (seed, epoch, sample) as in the loaders.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from uwlpd.errors import require
from uwlpd.loaders.datasets import FrameDataset, LoaderParams, SequenceDataset
from uwlpd.store.zarr_reads import set_read_threads
from uwlpd.training.config import Phase, TrainParams

require("torch", "models")

import torch  # noqa: E402
from torch import nn  # noqa: E402
from torch.utils.data import DataLoader, Sampler  # noqa: E402
from torch.utils.data import Dataset as TorchDataset  # noqa: E402

from uwlpd.models.loss import liquid_loss  # noqa: E402

PHASE_IDS: dict[Phase, int] = {"pretrain": 0, "full": 1}

Key = tuple[int, int]
"""A sample key: (epoch, index into the phase's dataset)."""


def batch_keys(n: int, batch: int, seed: int, phase: Phase, step: int) -> list[Key]:
    """The (epoch, index) keys of the batch of ``step`` (0-based, counted within the phase).

    A dataset smaller than a batch repeats its permutation to fill the batch.

    Example:
        >>> sorted(i for _, i in batch_keys(4, 2, 0, "full", 0) + batch_keys(4, 2, 0, "full", 1))
        [0, 1, 2, 3]
    """
    per_epoch = max(1, n // batch)
    epoch, position = divmod(step, per_epoch)
    order = np.random.default_rng([seed, PHASE_IDS[phase], epoch]).permutation(n)
    if n < batch:
        order = np.resize(order, batch)
    chosen = order[position * batch:(position + 1) * batch]
    return [(epoch, int(i)) for i in chosen]


class StepBatches(Sampler[list[Key]]):
    """Batches of keys for ``count`` steps starting at phase step ``first``."""

    def __init__(self, n: int, batch: int, seed: int, phase: Phase, first: int, count: int) -> None:
        self.n, self.batch, self.seed, self.phase = n, batch, seed, phase
        self.first, self.count = first, count

    def __iter__(self) -> Iterator[list[Key]]:
        for step in range(self.first, self.first + self.count):
            yield batch_keys(self.n, self.batch, self.seed, self.phase, step)

    def __len__(self) -> int:
        return self.count


class EpochSamples(TorchDataset[dict[str, Any]]):
    """A loader dataset addressed by (epoch, index): the epoch picks the crops."""

    def __init__(self, inner: FrameDataset | SequenceDataset) -> None:
        self.inner = inner

    def __len__(self) -> int:
        return len(self.inner)

    def __getitem__(self, key: Key) -> dict[str, Any]:
        epoch, index = key
        self.inner.set_epoch(epoch)
        return self.inner[index]


def loader_params(params: TrainParams, phase: Phase) -> LoaderParams:
    """The loader parameters of a phase: crops in pre-training, full frames after."""
    return LoaderParams(inputs=params.inputs, fusion=params.fusion, target=params.target, size=params.size,
                        crop_px=params.crop_px if phase == "pretrain" else None, seed=params.seed)


def phase_dataset(params: TrainParams, dataset: str, trial_ids: Sequence[str],
                  phase: Phase) -> FrameDataset | SequenceDataset:
    """Frames (FCN) or windows (MF-FCN: ``window``, LSTM-FCN: ``unroll`` frames) of the trials."""
    lp = loader_params(params, phase)
    if params.model == "fcn":
        return FrameDataset(dataset, list(trial_ids), params=lp)
    return SequenceDataset(dataset, list(trial_ids), window=params.frames_per_sample,
                           stride=params.window_stride, params=lp)


def _worker_init(_: int) -> None:
    """One thread per worker process for torch and for decoding reads: the workers are the parallelism."""
    torch.set_num_threads(1)
    set_read_threads(1)


def phase_loader(params: TrainParams, data: FrameDataset | SequenceDataset, phase: Phase, first: int,
                 count: int, *, pin_memory: bool = False) -> DataLoader[dict[str, Any]]:
    """A DataLoader yielding the batches of phase steps ``first .. first + count - 1``
    (in page-locked memory with ``pin_memory``, for a quick copy to a GPU)."""
    sampler = StepBatches(len(data), params.batch, params.seed, phase, first, count)
    return DataLoader(EpochSamples(data), batch_sampler=sampler, num_workers=params.workers,
                      worker_init_fn=_worker_init if params.workers else None, pin_memory=pin_memory)


def model_input(batch: dict[str, Any]) -> torch.Tensor | tuple[torch.Tensor, ...]:
    """The network input of a collated batch: a tensor, or a tuple for late fusion."""
    x = batch["input"]
    return x if isinstance(x, torch.Tensor) else tuple(x)


def logits_and_target(model: nn.Module, params: TrainParams,
                      batch: dict[str, Any]) -> tuple[torch.Tensor, torch.Tensor]:
    """Forward a batch; the target it is scored against (MF-FCN: the window's last frame)."""
    x, y = model_input(batch), batch["target"]
    if params.model == "fcn":
        return model(x), y
    if params.model == "mf-fcn":
        return model(x), y[:, -1]
    logits, _ = model(x)
    return logits, y


def train_step(model: nn.Module, optimizer: torch.optim.Optimizer, params: TrainParams,
               batch: dict[str, Any]) -> tuple[float, float]:
    """One optimizer step; returns (loss, fraction of liquid pixels in the target)."""
    optimizer.zero_grad(set_to_none=True)
    logits, target = logits_and_target(model, params, batch)
    loss = liquid_loss(logits, target, params.not_liquid_weight)
    loss.backward()  # type: ignore[no-untyped-call]
    optimizer.step()
    return float(loss.detach()), float(target.float().mean())
