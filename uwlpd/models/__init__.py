"""Reference models (FCN, MF-FCN, LSTM-FCN; PyTorch) and the optical-flow baseline (numpy).

The networks need torch (``pip install 'uwlpd[models]'``) and are imported on first use, so
:mod:`uwlpd.models.baseline` works without it. Models do no file I/O.
"""

from __future__ import annotations

import importlib
from typing import Any

from uwlpd.models.baseline import BaselineParams, baseline_confidence, baseline_from_frames

_LAZY = {
    "FCN": "fcn", "MFFCN": "mf_fcn", "LSTMFCN": "lstm_fcn", "ConvLSTMCell": "lstm_fcn",
    "InputBlock": "blocks", "LateFusionBlock": "blocks", "make_input_block": "blocks",
    "MODELS": "registry", "ModelSpec": "registry", "build_model": "registry",
    "build_from_spec": "registry", "count_parameters": "registry",
    "liquid_loss": "loss", "liquid_confidence": "loss",
}

__all__ = ["BaselineParams", "baseline_confidence", "baseline_from_frames", *sorted(_LAZY)]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from uwlpd.errors import require

        require("torch", "models")
        return getattr(importlib.import_module(f"uwlpd.models.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'uwlpd.models' has no attribute {name!r}")
