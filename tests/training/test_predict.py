"""Predictors score every frame once, causally, and chunking changes nothing."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

import uwlpd
from uwlpd.evaluation import precision_recall_curves
from uwlpd.loaders.datasets import LoaderParams, paper_window
from uwlpd.models import baseline_from_frames, build_model, liquid_confidence
from uwlpd.training import DataSelection, EvalParams, TrainParams, run_predictor
from uwlpd.training.predict import BaselinePredictor, ModelPredictor

from ..loaders.conftest import SIZE


def _all(predictor: Any, trial: Any) -> tuple[np.ndarray, np.ndarray]:
    chunks = list(predictor.predict(trial))
    return np.concatenate([c for c, _ in chunks]), np.concatenate([t for _, t in chunks])


def _trial(dataset: Path, trial_id: str = "r1") -> Any:
    return uwlpd.open_dataset(dataset).trial(trial_id)


def _inputs(trial: Any, inputs: str = "gray+flow") -> torch.Tensor:
    x: torch.Tensor = paper_window(trial, 0, len(trial), LoaderParams(inputs=inputs, size=SIZE))["input"]
    return x


def test_mf_fcn_sees_the_window_ending_at_each_frame(dataset: Path) -> None:
    torch.manual_seed(0)
    model = build_model("mf-fcn", "gray+flow", frames=3).eval()
    params = TrainParams(model="mf-fcn", window=3, size=SIZE, pretrain_steps=0, steps=1)
    trial = _trial(dataset)
    conf, truth = _all(ModelPredictor(model, params, chunk_frames=2), trial)
    x = _inputs(trial)
    with torch.no_grad():
        for t in (0, 1, 4):
            window = x[[max(0, i) for i in range(t - 2, t + 1)]][None]
            np.testing.assert_allclose(conf[t], liquid_confidence(model(window))[0].numpy(), atol=1e-5)
    assert conf.shape == truth.shape == (len(trial), SIZE[1], SIZE[0])


def test_lstm_fcn_runs_the_trial_as_one_sequence(dataset: Path) -> None:
    torch.manual_seed(0)
    model = build_model("lstm-fcn", "gray+flow").eval()
    params = TrainParams(model="lstm-fcn", size=SIZE, pretrain_steps=0, steps=1)
    trial = _trial(dataset)
    conf, _ = _all(ModelPredictor(model, params, chunk_frames=4), trial)
    with torch.no_grad():
        whole = liquid_confidence(model(_inputs(trial)[None])[0])[0].numpy()
    np.testing.assert_allclose(conf, whole, atol=1e-5)


def test_chunked_baseline_equals_the_whole_sequence(dataset: Path) -> None:
    trial = _trial(dataset)
    gray = np.stack([np.asarray(uwlpd.loaders.to_gray(c)) for c in trial.color[:]])
    whole = baseline_from_frames(gray, trial.depth[:])
    conf, truth = _all(BaselinePredictor(SIZE, work_size=SIZE, chunk_frames=2), trial)
    np.testing.assert_allclose(conf, whole, atol=1e-6)
    np.testing.assert_array_equal(truth, trial["labels/liquid"][:])


class _Oracle:
    name, size, label = "oracle", SIZE, "liquid"

    def predict(self, trial: Any) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        for start in range(0, len(trial), 4):
            truth = trial["labels/liquid"][start:start + 4]
            yield truth.astype(np.float32), truth


def test_counts_pool_every_frame_of_every_trial(dataset: Path) -> None:
    result = run_predictor(_Oracle(), DataSelection(dataset=str(dataset), query='domain == "robot"'),
                           EvalParams(slacks_px=(0, 2)))
    assert result.trial_ids == ["r0", "r1"] and result.frames == 12
    assert result.auc == {0: pytest.approx(1.0), 2: pytest.approx(1.0)}
    assert result.trial_auc["r1"] == {0: pytest.approx(1.0), 2: pytest.approx(1.0)}
    ds = uwlpd.open_dataset(dataset)
    truth = np.concatenate([ds.trial(t)["labels/liquid"][:] for t in ("r0", "r1")])
    direct = precision_recall_curves(truth.astype(np.float32), truth, (0, 2))
    np.testing.assert_array_equal(result.curves[2].recall, direct[2].recall)
