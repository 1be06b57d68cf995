"""The evaluation runner: a predictor over a dataset selection -> PR curves and AUC per slack.

Counts are pooled over every frame of every selected trial (:class:`~uwlpd.evaluation.PRCounts`,
linear time), at the evaluation size; the truth is resized with nearest neighbour. Outputs
(:func:`write_evaluation`)::

    OUT_DIR/pr.png     PR curve per slack, AUC in the legend
    OUT_DIR/pr.csv     slack_px, threshold, precision, recall
    OUT_DIR/auc.json   {"predictor", "dataset", "size", "trials", "frames", "true_px",
                        "auc": {"<slack>": AUC}, "trial_auc": {"<trial>": {"<slack>": AUC}},
                        "seconds"}

``trial_auc`` is each trial's own AUC (NaN, written ``null``, for a trial without liquid).
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from pydantic import ConfigDict, Field

from uwlpd.errors import EvaluationError
from uwlpd.evaluation import DEFAULT_SLACKS_PX, PRCounts, PRCurve, default_thresholds, pr_auc
from uwlpd.evaluation.table import write_pr_csv
from uwlpd.meta.base import ParamsModel
from uwlpd.progress import Progress, ProgressTask
from uwlpd.store.dataset import Dataset, open_dataset
from uwlpd.training.config import DataSelection
from uwlpd.training.predict import Predictor, load_predictor
from uwlpd.viz.pr import plot_pr_curves


class EvalParams(ParamsModel):
    """How to evaluate.

    Attributes:
        slacks_px: slacks to count (pixels, Chebyshev).
        thresholds: number of evenly spaced thresholds in [0, 1].
        size: evaluation (width, height); None = the run's size (400x300 for the baseline).
        step: checkpoint of a run to evaluate; None = the newest.
        chunk_frames: frames scored at once.
        device: where a network runs: ``auto`` (a CUDA GPU when there is one, else the CPU),
            ``cpu``, ``cuda`` or ``cuda:N``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    what: ClassVar[str] = "evaluation parameters"

    slacks_px: tuple[int, ...] = DEFAULT_SLACKS_PX
    thresholds: int = Field(101, ge=2, le=65534)
    size: tuple[int, int] | None = None
    step: int | None = Field(None, ge=0)
    chunk_frames: int = Field(16, gt=0)
    device: str = "auto"


@dataclass
class EvalResult:
    """PR curves and AUCs of one predictor on one selection."""

    predictor: str
    dataset: str
    size: tuple[int, int]
    trial_ids: list[str]
    frames: int
    curves: dict[int, PRCurve]
    seconds: float
    trial_auc: dict[str, dict[int, float]] = field(default_factory=dict)
    auc: dict[int, float] = field(init=False)

    def __post_init__(self) -> None:
        self.auc = {s: pr_auc(c) for s, c in sorted(self.curves.items())}

    def summary(self) -> dict[str, Any]:
        """What ``auc.json`` holds."""
        true_px = next(iter(self.curves.values())).true_px if self.curves else 0
        return {"predictor": self.predictor, "dataset": self.dataset, "size": list(self.size),
                "trials": self.trial_ids, "frames": self.frames, "true_px": true_px,
                "auc": _json_auc(self.auc),
                "trial_auc": {t: _json_auc(a) for t, a in self.trial_auc.items()},
                "seconds": round(self.seconds, 3)}


def _json_auc(auc: dict[int, float]) -> dict[str, float | None]:
    return {str(s): (None if math.isnan(a) else a) for s, a in auc.items()}


def _add_counts(total: PRCounts, part: PRCounts) -> None:
    """Add one trial's counts into the pooled counts (same thresholds and slacks)."""
    total.positive += part.positive
    total.true_px += part.true_px
    for s in total.slacks_px:
        total.correct[s] += part.correct[s]
        total.found[s] += part.found[s]


def run_predictor(predictor: Predictor, data: DataSelection, params: EvalParams | None = None,
                  progress: Progress | None = None) -> EvalResult:
    """Score every frame of the selected trials and count PR at every slack.

    Args:
        predictor: a :class:`~uwlpd.training.predict.Predictor`.
        data: dataset and selection.
        params: :class:`EvalParams` (``size`` and ``step`` are the predictor's business here).
        progress: gets an ``"evaluate"`` task in trials (``total``: the trials selected), each
            event naming the trial just counted, with its ``frames`` in ``info``.

    Raises:
        EvaluationError: no trials selected.
    """
    p = params or EvalParams()
    started = time.perf_counter()
    thresholds = default_thresholds(p.thresholds)
    counts = PRCounts(thresholds, p.slacks_px)
    frames = 0
    per_trial: dict[str, dict[int, float]] = {}
    with open_dataset(data.dataset) as ds:
        ids = _selected(ds, data)
        counter = ProgressTask(progress, "evaluate", len(ids), "trial")
        for trial_id in ids:
            trial_counts = PRCounts(thresholds, p.slacks_px)
            trial_frames = 0
            for confidence, truth in predictor.predict(ds.trial(trial_id)):
                trial_counts.update(confidence, truth)
                trial_frames += len(truth)
            frames += trial_frames
            _add_counts(counts, trial_counts)
            per_trial[trial_id] = {s: pr_auc(c) for s, c in trial_counts.curves().items()}
            counter.advance(item=trial_id, frames=trial_frames)
    return EvalResult(predictor.name, data.dataset, predictor.size, ids, frames, counts.curves(),
                      time.perf_counter() - started, per_trial)


def _selected(ds: Dataset, data: DataSelection) -> list[str]:
    """The trial ids ``data`` selects from the open ``ds`` (raises :class:`EvaluationError` for none)."""
    ids = data.select(ds)
    if not ids:
        raise EvaluationError(f"no trials selected from {data.dataset} (query {data.query!r}, "
                              f"split {data.split!r})")
    return ids


def evaluate(source: str | os.PathLike[str], data: DataSelection, params: EvalParams | None = None,
             progress: Progress | None = None) -> EvalResult:
    """Evaluate ``"baseline"`` or a run directory on a dataset selection (see :func:`run_predictor`).

    The selection is checked before the model is loaded, so a query that matches nothing fails at once.

    Raises:
        RunDirError: ``source`` is neither ``baseline`` nor a run directory with a checkpoint.
        EvaluationError: no trials selected, or bad slacks.
        TrainingError: ``params.device`` is not on this machine.
    """
    p = params or EvalParams()
    with open_dataset(data.dataset) as ds:
        _selected(ds, data)
    predictor = load_predictor(source, p.size, p.step, p.chunk_frames, p.device)
    return run_predictor(predictor, data, p, progress)


def write_evaluation(result: EvalResult, out_dir: str | os.PathLike[str]) -> dict[str, Path]:
    """Write ``pr.png``, ``pr.csv`` and ``auc.json`` into ``out_dir`` (created)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"png": out / "pr.png", "csv": out / "pr.csv", "json": out / "auc.json"}
    title = f"{result.predictor}: {len(result.trial_ids)} trials, {result.frames} frames"
    plot_pr_curves(paths["png"], result.curves, title)
    write_pr_csv(paths["csv"], result.curves)
    paths["json"].write_text(json.dumps(result.summary(), indent=2) + "\n")
    return paths
