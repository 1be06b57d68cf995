"""The run directory: every path of a training run, its ``run.json``, metrics log and checkpoints.

Layout::

    RUN_DIR/
      run.json                  RunInfo: params, data selection, resolved trial ids, model spec
      metrics.jsonl             one JSON object per logged step (see :data:`METRIC_FIELDS`)
      checkpoints/
        step-00001000.pt        {"step", "phase", "model_spec", "model", "optimizer", "rng"}

A checkpoint is written to a hidden ``.partial`` file and renamed, so a crash never leaves half of
one; the newest ``keep_checkpoints`` are kept. A run's weights are its newest checkpoint.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError

from uwlpd import __version__
from uwlpd.errors import CheckpointError, ParamsError, RunDirError
from uwlpd.training.config import RESUMABLE_CHANGES, DataSelection, TrainParams

RUN_FILE = "run.json"
METRICS_FILE = "metrics.jsonl"
CHECKPOINTS = "checkpoints"
CHECKPOINT_TEMPLATE = "step-{step:08d}.pt"
_CHECKPOINT_RE = re.compile(r"^step-(\d{8,})\.pt$")

METRIC_FIELDS = ("step", "phase", "loss", "liquid_fraction", "lr", "samples_per_s", "elapsed_s")
"""Keys of a metrics line: last step done, phase, mean loss and mean liquid pixel fraction over
the steps since the previous line, learning rate, samples/s over those steps, seconds since the
run (or its resumption) started."""


class RunInfo(BaseModel):
    """Contents of ``run.json``.

    ``params`` written before the loader options were nested (``inputs``, ``target``, ``size``,
    ``crop_px`` ... at the top level) read as today's :class:`TrainParams`
    (:data:`~uwlpd.training.config.LOADER_OPTIONS`); the file is rewritten in today's shape only
    when the run is resumed.
    """

    model_config = ConfigDict(extra="forbid")

    uwlpd_version: str
    created: str
    params: TrainParams
    data: DataSelection
    trial_ids: list[str]
    model: dict[str, Any]


class RunDir:
    """Paths of one run directory (nothing is created by constructing it)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.run_file = self.path / RUN_FILE
        self.metrics_file = self.path / METRICS_FILE
        self.checkpoints = self.path / CHECKPOINTS

    def checkpoint(self, step: int) -> Path:
        """Path of the checkpoint after ``step`` steps."""
        return self.checkpoints / CHECKPOINT_TEMPLATE.format(step=step)

    def checkpoint_steps(self) -> list[int]:
        """Steps that have a checkpoint, ascending."""
        if not self.checkpoints.is_dir():
            return []
        found = (_CHECKPOINT_RE.match(n) for n in os.listdir(self.checkpoints))
        return sorted(int(m[1]) for m in found if m)

    def latest_step(self) -> int | None:
        """Step of the newest checkpoint, or None."""
        steps = self.checkpoint_steps()
        return steps[-1] if steps else None

    def read_info(self) -> RunInfo:
        """The run's :class:`RunInfo`.

        Raises:
            RunDirError: no ``run.json`` or one that does not validate.
        """
        if not self.run_file.is_file():
            raise RunDirError(f"{self.path} is not a run directory (no {RUN_FILE}); train one with "
                              "`uwlpd train`")
        try:
            return RunInfo.model_validate_json(self.run_file.read_text())
        except (ValidationError, ParamsError) as exc:
            raise RunDirError(f"{self.run_file} is not a valid run file: {exc}") from None

    def write_info(self, info: RunInfo) -> None:
        """Write ``run.json`` (atomically)."""
        self.path.mkdir(parents=True, exist_ok=True)
        _atomic_write_text(self.run_file, info.model_dump_json(indent=2) + "\n")


def new_run_info(params: TrainParams, data: DataSelection, trial_ids: list[str],
                 model_spec: Mapping[str, Any]) -> RunInfo:
    """A :class:`RunInfo` stamped with this uwlpd's version and the current time."""
    created = dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    return RunInfo(uwlpd_version=__version__, created=created, params=params, data=data,
                   trial_ids=trial_ids, model=dict(model_spec))


def check_resumable(stored: RunInfo, params: TrainParams, data: DataSelection, trial_ids: list[str]) -> None:
    """Raise :class:`RunDirError` unless a run with ``params`` on ``data`` continues ``stored``.

    Only the fields in :data:`RESUMABLE_CHANGES` (e.g. ``steps``, to train longer) may differ.
    """
    old, new = stored.params.flat(), params.flat()
    changed = [k for k in old if k not in RESUMABLE_CHANGES and old[k] != new[k]]
    if stored.data != data:
        changed.append("data selection")
    elif stored.trial_ids != trial_ids:
        changed.append("trials selected (the dataset changed)")
    if changed:
        detail = "; ".join(f"{k}: {old[k]!r} -> {new[k]!r}" if k in old else k for k in changed)
        allowed = ", ".join(sorted(RESUMABLE_CHANGES))
        raise RunDirError(f"cannot resume the {stored.params.model} run: {detail} (a resumed run may change "
                          f"only {allowed}); train into a new run directory instead")


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.partial")
    tmp.write_text(text)
    os.replace(tmp, path)


# -- metrics ---------------------------------------------------------------------------


def append_metrics(run: RunDir, row: Mapping[str, Any]) -> None:
    """Append one line to ``metrics.jsonl``."""
    with open(run.metrics_file, "a") as f:
        f.write(json.dumps(dict(row), sort_keys=False) + "\n")


def read_metrics(run: RunDir) -> list[dict[str, Any]]:
    """Every line of ``metrics.jsonl`` (empty when there is none)."""
    if not run.metrics_file.is_file():
        return []
    with open(run.metrics_file) as f:
        return [json.loads(line) for line in f if line.strip()]


def truncate_metrics(run: RunDir, step: int) -> None:
    """Drop the lines after ``step`` (they will be redone by a resumed run)."""
    rows = [r for r in read_metrics(run) if int(r.get("step", 0)) <= step]
    _atomic_write_text(run.metrics_file, "".join(json.dumps(r) + "\n" for r in rows))


# -- checkpoints -----------------------------------------------------------------------


def save_checkpoint(run: RunDir, step: int, state: Mapping[str, Any], keep: int) -> Path:
    """Write the checkpoint of ``step`` atomically and drop all but the newest ``keep`` (0 = all).

    Args:
        run: the run directory.
        step: steps done.
        state: what to save (tensors, numbers, strings, nested dicts and lists).
        keep: checkpoints to keep.
    """
    import torch

    run.checkpoints.mkdir(parents=True, exist_ok=True)
    path = run.checkpoint(step)
    tmp = path.with_name(f".{path.name}.partial")
    torch.save(dict(state), tmp)
    os.replace(tmp, path)
    if keep:
        for old in run.checkpoint_steps()[:-keep]:
            run.checkpoint(old).unlink(missing_ok=True)
    return path


def load_checkpoint(location: str | os.PathLike[str], step: int | None = None) -> dict[str, Any]:
    """A checkpoint: the file itself, or a run directory's newest (or its ``step``).

    Raises:
        RunDirError: the run has no checkpoint (of that step).
        CheckpointError: the file cannot be read.
    """
    import torch

    path = Path(location)
    if path.is_dir():
        run = RunDir(path)
        steps = run.checkpoint_steps()
        if not steps or (step is not None and step not in steps):
            have = ", ".join(map(str, steps)) or "none"
            want = f"step {step}" if step is not None else "any checkpoint"
            raise RunDirError(f"{path} has no checkpoint of {want} (it has: {have})")
        path = run.checkpoint(step if step is not None else steps[-1])
    try:
        loaded: dict[str, Any] = torch.load(path, map_location="cpu", weights_only=True)
    except (OSError, RuntimeError, ValueError) as exc:
        raise CheckpointError(f"cannot read checkpoint {path}: {exc}") from None
    if not isinstance(loaded, dict) or "model" not in loaded:
        raise CheckpointError(f"{path} is not a uwlpd checkpoint (no model weights)")
    return loaded
