"""The loop: run directory, checkpoints, metrics log, resume, every network, init from a run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from uwlpd.errors import RunDirError
from uwlpd.training import DataSelection, RunDir, load_checkpoint, read_metrics, train
from uwlpd.training.loop import init_weights

from .conftest import fast_params


def _weights(run: Path) -> dict[str, torch.Tensor]:
    return load_checkpoint(run)["model"]  # type: ignore[no-any-return]


def test_a_run_writes_its_directory(dataset: Path, tmp_path: Path) -> None:
    params = fast_params(keep_checkpoints=2, workers=1)
    result = train(DataSelection(dataset=str(dataset), query='domain == "robot"'), tmp_path / "run", params)
    run = RunDir(tmp_path / "run")
    info = run.read_info()
    assert (result.start_step, result.step) == (0, 3)
    assert info.trial_ids == ["r0", "r1"] and info.params == params and info.model["name"] == "fcn"
    assert run.checkpoint_steps() == [2, 3]  # keep 2
    rows = read_metrics(run)
    assert [r["step"] for r in rows] == [1, 2, 3]
    assert [r["phase"] for r in rows] == ["pretrain", "full", "full"]
    assert all(r["loss"] > 0 and r["lr"] == params.lr for r in rows)
    state = load_checkpoint(run.path)
    assert state["step"] == 3 and state["optimizer"]["state"][0]["step"] == 3


def test_resume_continues_from_the_last_checkpoint(dataset: Path, tmp_path: Path) -> None:
    data = DataSelection(dataset=str(dataset))
    train(data, tmp_path / "straight", fast_params(steps=3))
    train(data, tmp_path / "stopped", fast_params(steps=1))
    run = RunDir(tmp_path / "stopped")
    result = train(data, run.path, fast_params(steps=3), resume=True)
    assert (result.start_step, result.step) == (2, 4)
    state = load_checkpoint(run.path)
    assert state["step"] == 4 and state["optimizer"]["state"][0]["step"] == 4
    straight, resumed = _weights(tmp_path / "straight"), state["model"]
    assert all(torch.allclose(straight[k], resumed[k], atol=1e-6) for k in straight)
    assert [r["step"] for r in read_metrics(run)] == [1, 2, 3, 4]


def test_resume_drops_metrics_logged_after_the_checkpoint(dataset: Path, tmp_path: Path) -> None:
    data = DataSelection(dataset=str(dataset))
    train(data, tmp_path / "run", fast_params())
    run = RunDir(tmp_path / "run")
    run.checkpoint(3).unlink()  # as if the run died after logging step 3
    train(data, run.path, fast_params(), resume=True)
    assert [r["step"] for r in read_metrics(run)] == [1, 2, 3]


def test_a_used_run_directory_needs_resume_and_the_same_recipe(dataset: Path, tmp_path: Path) -> None:
    data = DataSelection(dataset=str(dataset))
    train(data, tmp_path / "run", fast_params(steps=1))
    with pytest.raises(RunDirError, match="--resume"):
        train(data, tmp_path / "run", fast_params(steps=1))
    with pytest.raises(RunDirError, match="batch_size"):
        train(data, tmp_path / "run", fast_params(steps=2, batch_size=3), resume=True)
    with pytest.raises(RunDirError, match="data selection"):
        train(DataSelection(dataset=str(dataset), query="fill > 0"), tmp_path / "run", fast_params(steps=2),
              resume=True)
    with pytest.raises(RunDirError, match="not a run directory"):
        train(data, tmp_path / "none", fast_params(), resume=True)
    done = train(data, tmp_path / "run", fast_params(steps=1), resume=True)
    assert done.step == done.start_step == 2


@pytest.mark.parametrize(("model", "fusion"), [("mf-fcn", "early"), ("lstm-fcn", "late")])
def test_sequence_networks_train(dataset: Path, tmp_path: Path, model: str, fusion: str) -> None:
    params = fast_params(model=model, fusion=fusion, pretrain_steps=1, steps=1, batch_size=1)
    result = train(DataSelection(dataset=str(dataset), trials=("r1",)), tmp_path / "run", params)
    assert result.step == 2 and result.loss is not None
    assert json.loads((tmp_path / "run" / "run.json").read_text())["model"]["name"] == model


def test_init_copies_the_weights_that_fit(dataset: Path, tmp_path: Path) -> None:
    from uwlpd.models import build_model

    train(DataSelection(dataset=str(dataset)), tmp_path / "fcn", fast_params(steps=1))
    lstm = build_model("lstm-fcn", "gray+flow")
    copied = init_weights(lstm, tmp_path / "fcn")
    fcn = _weights(tmp_path / "fcn")
    assert copied == len([k for k in fcn if k.startswith(("block.", "upsample."))])
    assert torch.equal(lstm.state_dict()["block.layers.0.0.weight"], fcn["block.layers.0.0.weight"])


def test_tracking_on_sim_trials(dataset: Path, tmp_path: Path) -> None:
    params = fast_params(model="lstm-fcn", inputs="objects", label="liquid_all", pretrain_steps=0, steps=1,
                         batch_size=1)
    result = train(DataSelection(dataset=str(dataset), query='domain == "sim"'), tmp_path / "run", params)
    assert result.step == 1 and RunDir(tmp_path / "run").read_info().trial_ids == ["s0"]


def test_resume_before_the_first_checkpoint_starts_over(dataset: Path, tmp_path: Path) -> None:
    data = DataSelection(dataset=str(dataset))
    train(data, tmp_path / "run", fast_params(steps=1))
    run = RunDir(tmp_path / "run")
    for step in run.checkpoint_steps():
        run.checkpoint(step).unlink()
    result = train(data, run.path, fast_params(steps=1), resume=True)
    assert (result.start_step, result.step) == (0, 2)
    assert [r["step"] for r in read_metrics(run)] == [1, 2]
