"""Predictors: liquid confidence for every frame of a trial, from a trained run or the baseline.

A predictor yields, chunk by chunk along a trial, ``(confidence, truth)``: (n, H, W) float32 in
[0, 1] and (n, H, W) uint8, both at the evaluation size (its ``size``). Networks run causally:

- FCN: frame by frame.
- MF-FCN: the window of ``window`` frames ending at each frame (frame 0 repeated before the
  start, as the model docs say); the input block runs once per frame and its features are reused
  by every window that holds the frame.
- LSTM-FCN: the whole trial as one sequence, in chunks with the state carried over.

The baseline runs at the paper's 400x300 (:data:`~uwlpd.loaders.inputs.FULL_SIZE`) on gray
frames, with the < 1 m depth mask where the trial has depth, reusing the magnitude channel of a
``cache/flow`` made at 400x300; its confidence is then resized to the evaluation size.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any, Protocol

import numpy as np

from uwlpd.errors import RunDirError, require
from uwlpd.loaders import inputs as I
from uwlpd.loaders.flowcache import cached_flow, flow_from_gray, partner_range
from uwlpd.models.baseline import BaselineParams, baseline_confidence
from uwlpd.training.config import TrainParams
from uwlpd.training.rundir import RunDir, load_checkpoint

require("torch", "models")

import torch  # noqa: E402
from torch import nn  # noqa: E402

from uwlpd.loaders.datasets import paper_window  # noqa: E402
from uwlpd.models.loss import liquid_confidence  # noqa: E402
from uwlpd.models.registry import build_from_spec  # noqa: E402
from uwlpd.training.device import resolve_device, to_device  # noqa: E402

Chunk = tuple[np.ndarray, np.ndarray]
"""(confidence (n, H, W) float32, truth (n, H, W) uint8)."""


class Predictor(Protocol):
    """Something that scores every frame of a trial."""

    name: str
    size: tuple[int, int]
    label: str

    def predict(self, trial: Any) -> Iterator[Chunk]:
        """Chunks of (confidence, truth) in frame order, covering every frame once."""
        ...


def resize_scores(scores: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resize (n, h, w) float32 scores to ``size`` (width, height); area when shrinking."""
    if scores.shape[2:0:-1] == tuple(size):
        return scores
    return np.stack([I.resize_image(s, size) for s in scores]).astype(np.float32)


def truth_at(trial: Any, label: str, start: int, stop: int, size: tuple[int, int]) -> np.ndarray:
    """Labels ``label`` of frames ``start .. stop - 1`` resized (nearest) to ``size``."""
    return np.stack([I.resize_labels(y, size) for y in trial[label][start:stop]]).astype(np.uint8)


class ModelPredictor:
    """A trained network on whole trials (see the module docstring).

    Args:
        model: the network (its ``spec`` names the kind).
        params: the run's :class:`TrainParams` (its loader's inputs, fusion and label; window).
        size: evaluation (width, height); default the run's ``size``.
        chunk_frames: frames read and scored at once.
        name: shown in reports.
        device: where the network runs (``auto``: a CUDA GPU when there is one).
    """

    def __init__(self, model: nn.Module, params: TrainParams, size: tuple[int, int] | None = None,
                 chunk_frames: int = 16, name: str = "model", device: str = "auto") -> None:
        self.device = resolve_device(device)
        self.model, self.params, self.name = model.to(self.device).eval(), params, name
        self.size = _wh(size or params.loader.size)
        self.label: str = params.loader.label
        self.chunk = max(1, chunk_frames)
        self.loader = params.loader.model_copy(update={"size": self.size, "crop_px": None,
                                                       "ignore_invalid": False})

    def _inputs(self, trial: Any, start: int, stop: int) -> tuple[Any, np.ndarray]:
        window = paper_window(trial, start, stop, self.loader)
        return window["input"], window["label"].numpy()

    def predict(self, trial: Any) -> Iterator[Chunk]:
        """Chunks of (confidence, truth) over the trial, in frame order."""
        carry: Any = None  # LSTM state or MF-FCN feature tail
        for start in range(0, len(trial), self.chunk):
            stop = min(start + self.chunk, len(trial))
            x, truth = self._inputs(trial, start, stop)
            with torch.inference_mode():
                conf, carry = self._score(to_device(x, self.device), carry)
            yield conf.cpu().numpy().astype(np.float32), truth.astype(np.uint8)

    def _score(self, x: Any, carry: Any) -> tuple[torch.Tensor, Any]:
        """(n, H, W) confidences of a chunk's inputs, and what the next chunk needs."""
        kind = self.params.model
        if kind == "fcn":
            rows = range(0, _length(x), 4)
            return torch.cat([liquid_confidence(self.model(_rows(x, i, i + 4))) for i in rows]), None
        if kind == "lstm-fcn":
            logits, state = self.model(_batched(x), carry)
            return liquid_confidence(logits)[0], state
        return self._mf_chunk(x, carry)

    def _mf_chunk(self, x: Any, tail: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        """MF-FCN confidences of a chunk; ``tail`` holds the previous ``window - 1`` frame features."""
        model, frames = self.model, self.params.window
        features = model.block(x)  # type: ignore[operator]
        if tail is None:
            tail = features[:1].expand(frames - 1, *features.shape[1:])
        buffer = torch.cat([tail, features])
        out = []
        for t in range(features.shape[0]):
            stacked = buffer[t:t + frames].reshape(1, -1, *features.shape[2:])
            logits = model.upsample(model.head(stacked), (self.size[1], self.size[0]))  # type: ignore[operator]
            out.append(liquid_confidence(logits)[0])
        return torch.stack(out), buffer[buffer.shape[0] - (frames - 1):]


def _wh(size: tuple[int, int] | list[int]) -> tuple[int, int]:
    return int(size[0]), int(size[1])


def _length(x: Any) -> int:
    return int(x.shape[0] if isinstance(x, torch.Tensor) else x[0].shape[0])


def _rows(x: Any, start: int, stop: int) -> Any:
    return x[start:stop] if isinstance(x, torch.Tensor) else tuple(t[start:stop] for t in x)


def _batched(x: Any) -> Any:
    return x[None] if isinstance(x, torch.Tensor) else tuple(t[None] for t in x)


class BaselinePredictor:
    """The paper's optical-flow baseline (see the module docstring).

    Args:
        size: evaluation (width, height).
        params: :class:`BaselineParams`.
        work_size: (width, height) the baseline runs at (the paper: 400x300).
        chunk_frames: frames processed at once (plus the temporal filter's context).
    """

    name = "baseline"
    label = "liquid"

    def __init__(self, size: tuple[int, int] = I.FULL_SIZE, params: BaselineParams | None = None,
                 work_size: tuple[int, int] = I.FULL_SIZE, chunk_frames: int = 64) -> None:
        self.size, self.work_size = _wh(size), _wh(work_size)
        self.params = params or BaselineParams()
        self.chunk = max(1, chunk_frames)

    def predict(self, trial: Any) -> Iterator[Chunk]:
        frames = len(trial)
        before, after = (self.params.temporal_frames - 1) // 2, self.params.temporal_frames // 2
        chunk = frames if self.params.normalize == "sequence" else self.chunk
        cache = cached_flow(trial, self.work_size)
        for start in range(0, frames, chunk):
            stop = min(start + chunk, frames)
            lo, hi = max(0, start - before), min(frames, stop + after)
            magnitude = self._magnitude(trial, cache, lo, hi)
            depth = self._depth(trial, lo, hi)
            conf = baseline_confidence(magnitude, depth, self.params)[start - lo:stop - lo]
            yield resize_scores(conf, self.size), truth_at(trial, "labels/liquid", start, stop, self.size)

    def _magnitude(self, trial: Any, cache: Any, lo: int, hi: int) -> np.ndarray:
        if cache is not None:
            return np.asarray(cache[lo:hi][..., 2], np.float32)
        first, last = partner_range(lo, hi, len(trial))
        color = trial.color[first:last + 1]
        gray = np.stack([I.to_gray(I.resize_image(c, self.work_size)) for c in color])
        return np.stack([flow_from_gray(gray, first, i, len(trial))[2] for i in range(lo, hi)])

    def _depth(self, trial: Any, lo: int, hi: int) -> np.ndarray | None:
        if "depth" not in trial.arrays:
            return None
        return np.stack([I.resize_labels(d, self.work_size) for d in trial.depth[lo:hi]])


def load_predictor(source: str | os.PathLike[str], size: tuple[int, int] | None = None,
                   step: int | None = None, chunk_frames: int = 16,
                   device: str = "auto") -> ModelPredictor | BaselinePredictor:
    """``"baseline"``, or the network of a run directory (its newest checkpoint, or ``step``'s).

    Args:
        source: ``baseline`` or a run directory.
        size: evaluation (width, height); default the run's size (400x300 for the baseline).
        step: checkpoint to load (default the newest).
        chunk_frames: frames scored at once.
        device: where the network runs (:func:`uwlpd.training.device.resolve_device`).

    Raises:
        RunDirError: not a run directory, or no such checkpoint.
        TrainingError: ``device`` is not on this machine.
    """
    if os.fspath(source) == "baseline":
        return BaselinePredictor(size or I.FULL_SIZE)
    run = RunDir(source)
    info = run.read_info()
    state = load_checkpoint(run.path, step)
    model = build_from_spec(state.get("model_spec") or info.model)
    try:
        model.load_state_dict(state["model"])
    except RuntimeError as exc:
        raise RunDirError(f"the checkpoint in {run.path} does not fit its model: {exc}") from None
    name = f"{info.params.model} {info.params.loader.inputs} ({run.path.name}, step {state.get('step')})"
    return ModelPredictor(model, info.params, size, chunk_frames, name, device)

