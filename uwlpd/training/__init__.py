"""Training and evaluating the reference networks: run directories, the recipe, the loop, PR curves.

:mod:`uwlpd.training.config` (the recipe as :class:`TrainParams`) and
:mod:`uwlpd.training.rundir` need no torch; the loop, the predictors and the evaluation runner
do (``pip install 'uwlpd[models]'``) and are imported on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

from uwlpd.training.config import PAPER_BATCH, DataSelection, TrainParams
from uwlpd.training.rundir import RunDir, RunInfo, load_checkpoint, read_metrics

_LAZY = {
    "train": "loop", "TrainResult": "loop", "init_weights": "loop",
    "evaluate": "runner", "EvalParams": "runner", "EvalResult": "runner", "run_predictor": "runner",
    "write_evaluation": "runner", "load_predictor": "predict", "BaselinePredictor": "predict",
    "ModelPredictor": "predict",
}

__all__ = ["PAPER_BATCH", "DataSelection", "RunDir", "RunInfo", "TrainParams", "load_checkpoint",
           "read_metrics", *sorted(_LAZY)]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(f"uwlpd.training.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'uwlpd.training' has no attribute {name!r}")
