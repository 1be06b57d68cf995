"""The training loop: phases, checkpoints, resume, metrics log and progress.

``train(data, run_dir, params)`` trains ``params.model`` on the selected trials: first
``pretrain_steps`` steps on crops around liquid, then ``steps`` steps on full frames, with Adam.
Every ``checkpoint_every`` steps and at the end of each phase it writes a checkpoint (model and
optimizer state, step counter). ``resume=True`` continues a run from its newest checkpoint: the
same step counter, optimizer state and sample order (:mod:`uwlpd.training.batches`), so a run
stopped and resumed ends with the same weights as one that was never stopped. Lines of
``metrics.jsonl`` after that checkpoint are dropped before they are redone.

SIGINT (Ctrl-C) or SIGTERM stops a run after the step in progress: it writes a checkpoint of
that step and raises :class:`~uwlpd.errors.TrainingInterrupted`, so ``resume=True`` continues
from where it stopped. Progress goes to the ``progress`` callback after every step (a ``"train"``
task, :mod:`uwlpd.progress`), and lines of step, phase, loss, steps/s and ETA are logged
(``uwlpd.training.loop`` logger, INFO: shown only where the application shows INFO, as
``uwlpd train`` does when stderr is not a terminal) at the metrics lines, at most one per
:data:`LOG_INTERVAL_S`, plus the first and the last.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uwlpd.errors import RunDirError, TrainingError, TrainingInterrupted, require
from uwlpd.progress import Progress, ProgressTask
from uwlpd.training.config import DataSelection, Phase, TrainParams
from uwlpd.training.rundir import (
    RunDir,
    append_metrics,
    check_resumable,
    load_checkpoint,
    new_run_info,
    save_checkpoint,
    truncate_metrics,
)

require("torch", "models")

import torch  # noqa: E402
from torch import nn  # noqa: E402

from uwlpd.models.registry import ModelSpec, build_model  # noqa: E402
from uwlpd.training.batches import phase_dataset, phase_loader, train_step  # noqa: E402
from uwlpd.training.device import resolve_device, to_device  # noqa: E402

CHECKPOINT_FORMAT = "uwlpd-checkpoint-1"

LOG_INTERVAL_S = 30.0
"""Least seconds between two logged progress lines."""

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainResult:
    """What a call to :func:`train` did.

    Attributes:
        run_dir: the run directory.
        start_step: steps already done when it started (0 for a new run).
        step: steps done when it returned.
        loss: mean loss of the last logged steps (None when no step ran).
        seconds: wall time of this call.
    """

    run_dir: Path
    start_step: int
    step: int
    loss: float | None
    seconds: float


def resolve_trials(data: DataSelection) -> list[str]:
    """The trial ids a selection names (raises :class:`TrainingError` when it names none)."""
    ids = data.trial_ids()
    if not ids:
        raise TrainingError(f"no trials selected from {data.dataset} (query {data.query!r}, "
                            f"split {data.split!r})")
    return ids


def _prepare_run(run: RunDir, params: TrainParams, data: DataSelection, trial_ids: list[str],
                 spec: dict[str, Any], resume: bool) -> int:
    """Write ``run.json`` and return the step to start from."""
    if resume:
        stored = run.read_info()
        check_resumable(stored, params, data, trial_ids)
        run.write_info(stored.model_copy(update={"params": params}))
        return run.latest_step() or 0
    if run.run_file.exists() or run.checkpoint_steps():
        raise RunDirError(f"{run.path} already holds a run; pass --resume to continue it, or choose another "
                          "directory")
    run.write_info(new_run_info(params, data, trial_ids, spec))
    return 0


def _restore(run: RunDir, step: int, model: nn.Module, optimizer: torch.optim.Optimizer) -> None:
    state = load_checkpoint(run.path, step)
    try:
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
    except (KeyError, RuntimeError, ValueError) as exc:
        raise RunDirError(f"checkpoint of step {step} in {run.path} does not fit the model: {exc}") from None


def init_weights(model: nn.Module, source: str | os.PathLike[str]) -> int:
    """Copy the weights of ``source`` (run dir or checkpoint) whose name and shape match.

    Returns:
        Number of tensors copied.

    Raises:
        TrainingError: none matched.
    """
    theirs = load_checkpoint(source)["model"]
    mine = model.state_dict()
    matching = {k: v for k, v in theirs.items() if k in mine and mine[k].shape == v.shape}
    if not matching:
        raise TrainingError(f"no weights of {source} fit this model (names and shapes differ)")
    model.load_state_dict(matching, strict=False)
    return len(matching)


class _Tracker:
    """Means over the steps since the last metrics line."""

    def __init__(self, lr: float) -> None:
        self.lr, self.begin = lr, time.perf_counter()
        self._reset()
        self.last_loss: float | None = None

    def _reset(self) -> None:
        self.losses: list[float] = []
        self.liquid: list[float] = []
        self.samples, self.since = 0, time.perf_counter()

    def add(self, loss: float, liquid: float, samples: int) -> None:
        self.losses.append(loss)
        self.liquid.append(liquid)
        self.samples += samples

    def row(self, step: int, phase: Phase) -> dict[str, Any]:
        now = time.perf_counter()
        self.last_loss = sum(self.losses) / max(len(self.losses), 1)
        row = {"step": step, "phase": phase, "loss": self.last_loss,
               "liquid_fraction": sum(self.liquid) / max(len(self.liquid), 1), "lr": self.lr,
               "samples_per_s": self.samples / max(now - self.since, 1e-9),
               "elapsed_s": now - self.begin}
        self._reset()
        return row


def model_spec(model: nn.Module) -> dict[str, Any]:
    """The :class:`~uwlpd.models.ModelSpec` a built model carries, as a JSON-able dict."""
    spec = getattr(model, "spec", None)
    return spec.model_dump(mode="json") if isinstance(spec, ModelSpec) else {}


def _checkpoint_state(step: int, phase: Phase, model: nn.Module, optimizer: torch.optim.Optimizer,
                      params: TrainParams) -> dict[str, Any]:
    return {"format": CHECKPOINT_FORMAT, "step": step, "phase": phase, "model_spec": model_spec(model),
            "params": params.model_dump(mode="json"),
            "model": model.state_dict(), "optimizer": optimizer.state_dict()}


@dataclass
class _Session:
    """Everything one training call works with."""

    run: RunDir
    params: TrainParams
    dataset: str
    trial_ids: list[str]
    model: nn.Module
    optimizer: torch.optim.Optimizer
    tracker: _Tracker
    device: torch.device
    lines: _ProgressLines
    counter: ProgressTask
    stop: _StopSignal = field(default_factory=lambda: _StopSignal())

    def run_phases(self, start: int) -> int:
        """Train from step ``start`` to the end; returns the steps done.

        Raises:
            TrainingInterrupted: a stop signal came; the step in progress was finished and saved.
        """
        p, done = self.params, start
        self.model.train()
        for phase, begin, end in p.phases():
            if done >= end:
                continue
            samples = phase_dataset(p, self.dataset, self.trial_ids, phase)
            pin = self.device.type == "cuda"
            batches = phase_loader(p, samples, phase, done - begin, end - done, pin_memory=pin)
            try:
                for batch in batches:
                    loss, liquid = train_step(self.model, self.optimizer, p, to_device(batch, self.device))
                    done += 1
                    self.tracker.add(loss, liquid, int(batch["label"].shape[0]))
                    self.counter.advance(phase=phase, loss=loss, steps_per_s=self.lines.rate(done))
                    self._record(done, phase, done == end)
                    if self.stop.name:
                        break
            except Exception:
                # Ctrl-C reaches the whole process group: a loader whose workers it stopped
                # fails, and that failure is the stop.
                if not self.stop.name:
                    raise
            if self.stop.name and done < p.total_steps:
                self._interrupt(done, phase)
        return done

    def _record(self, done: int, phase: Phase, phase_end: bool) -> None:
        p = self.params
        if done % p.log_every == 0 or phase_end:
            row = self.tracker.row(done, phase)
            append_metrics(self.run, row)
            self.lines.maybe_log(row, last=done == p.total_steps)
        if done % p.checkpoint_every == 0 or phase_end:
            self._save(done, phase)

    def _save(self, done: int, phase: Phase) -> Path:
        state = _checkpoint_state(done, phase, self.model, self.optimizer, self.params)
        return save_checkpoint(self.run, done, state, self.params.keep_checkpoints)

    def _interrupt(self, done: int, phase: Phase) -> None:
        path = self.run.checkpoint(done)
        if not path.is_file():
            path = self._save(done, phase)
        raise TrainingInterrupted(
            f"{self.stop.name} stopped training of {self.run.path} at step {done} of {self.params.total_steps}; "
            f"checkpoint {path} written", step=done, checkpoint=str(path), signal_name=self.stop.name)


class _StopSignal:
    """Which stop signal (SIGINT, SIGTERM) arrived, if any."""

    def __init__(self) -> None:
        self.name = ""

    @contextmanager
    def catching(self) -> Iterator[None]:
        """Record SIGINT and SIGTERM instead of dying, while inside (main thread only)."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        signals = (signal.SIGINT, signal.SIGTERM)
        previous = {s: signal.getsignal(s) for s in signals}

        def note(signum: int, _frame: object) -> None:
            self.name = signal.Signals(signum).name

        for s in signals:
            signal.signal(s, note)
        try:
            yield
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)


class _ProgressLines:
    """Progress as log lines (for logs, CI, batch jobs) and the pace of this call."""

    def __init__(self, total: int, start: int) -> None:
        self.total, self.start = total, start
        self.begin = time.perf_counter()
        self.last: float | None = None

    def rate(self, step: int) -> float:
        """Steps per second since this call began."""
        return (step - self.start) / max(time.perf_counter() - self.begin, 1e-9)

    def maybe_log(self, row: dict[str, Any], *, last: bool) -> None:
        now = time.perf_counter()
        if self.last is not None and now - self.last < LOG_INTERVAL_S and not last:
            return
        self.last = now
        step = int(row["step"])
        rate = self.rate(step)
        eta = (self.total - step) / rate if rate > 0 else float("inf")
        log.info("step %d/%d (%s) loss %.4f, %.2f steps/s, ETA %s", step, self.total, row["phase"],
                 row["loss"], rate, _duration(eta))


def _duration(seconds: float) -> str:
    """``1h02m``, ``3m05s`` or ``12s``."""
    if seconds == float("inf"):
        return "unknown"
    s = round(seconds)
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    return f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s"


def train(data: DataSelection, run_dir: str | os.PathLike[str], params: TrainParams | None = None, *,
          resume: bool = False, progress: Progress | None = None) -> TrainResult:
    """Train a reference network on a dataset selection into a run directory.

    Args:
        data: dataset and trial selection.
        run_dir: the run directory (created; see :mod:`uwlpd.training.rundir`).
        params: :class:`TrainParams` (default: the paper's recipe).
        resume: continue the run in ``run_dir`` from its newest checkpoint.
        progress: gets a ``"train"`` task in steps: a first event at the step it starts from (0,
            or the resumed step; ``total`` is every phase's steps), then one after every step with
            ``info`` ``phase``, ``loss`` (that step's) and ``steps_per_s`` (since this call began).

    Raises:
        RunDirError: ``run_dir`` holds a run and ``resume`` is false, or the stored run differs.
        TrainingError: no trials, nothing fits, or ``params.device`` is not on this machine.
        LoaderError: the trials cannot give samples (e.g. all shorter than a window).
        TrainingInterrupted: SIGINT or SIGTERM came; the last finished step was saved.
    """
    p = params or TrainParams()
    started = time.perf_counter()
    if p.threads:
        torch.set_num_threads(p.threads)
    trial_ids = resolve_trials(data)
    torch.manual_seed(p.seed)
    device = resolve_device(p.device)
    model = build_model(p.model, p.loader.inputs, p.loader.fusion, **p.model_options()).to(device)
    optimizer = torch.optim.Adam(model.parameters(), lr=p.lr)
    run = RunDir(run_dir)
    spec = model_spec(model)
    start = _prepare_run(run, p, data, trial_ids, spec, resume)
    if resume:
        truncate_metrics(run, start)
    if start:
        _restore(run, start, model, optimizer)
    elif p.init_from:
        init_weights(model, p.init_from)
    lines = _ProgressLines(p.total_steps, start)
    counter = ProgressTask(progress, "train", p.total_steps, "step", done=start)
    session = _Session(run, p, data.dataset, trial_ids, model, optimizer, _Tracker(p.lr), device, lines, counter)
    with session.stop.catching():
        step = session.run_phases(start)
    return TrainResult(run.path, start, step, session.tracker.last_loss, time.perf_counter() - started)
