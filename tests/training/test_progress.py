"""Training and evaluation progress: every step with its loss, a resumed run from its step, trials evaluated."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

from uwlpd.progress import ProgressEvent
from uwlpd.training import DataSelection, RunDir, read_metrics, train
from uwlpd.training.runner import EvalParams, evaluate

from ..progress_checks import completed_task
from .conftest import fast_params


def test_every_step_reports_its_phase_and_loss(dataset: Path, tmp_path: Path) -> None:
    data = DataSelection(dataset=str(dataset))
    events: list[ProgressEvent] = []
    result = train(data, tmp_path / "run", fast_params(), progress=events.append)  # 1 pretrain + 2 full steps
    steps = completed_task(events, "train", 3, "step")
    assert [e.done for e in steps] == [0, 1, 2, 3]
    assert [e.info["phase"] for e in steps[1:]] == ["pretrain", "full", "full"]
    # log_every=1: each metrics line is one step's loss, the same the event carried
    assert [e.info["loss"] for e in steps[1:]] == [row["loss"] for row in read_metrics(RunDir(tmp_path / "run"))]
    assert steps[-1].info["loss"] == result.loss
    assert all(float(e.info["steps_per_s"]) > 0 for e in steps[1:])  # type: ignore[arg-type]


def test_a_resumed_run_counts_from_its_step(dataset: Path, tmp_path: Path) -> None:
    data = DataSelection(dataset=str(dataset))
    train(data, tmp_path / "run", fast_params())
    events: list[ProgressEvent] = []
    train(data, tmp_path / "run", fast_params(steps=4), resume=True, progress=events.append)
    steps = completed_task(events, "train", 5, "step", start=3)
    assert [e.done for e in steps] == [3, 4, 5]


def test_progress_lines_are_logged_for_whoever_shows_info(dataset: Path, tmp_path: Path,
                                                          caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.INFO, logger="uwlpd.training.loop"):
        train(DataSelection(dataset=str(dataset)), tmp_path / "run", fast_params())
    lines = [r.getMessage() for r in caplog.records if r.name == "uwlpd.training.loop"]
    assert lines[0].startswith("step 1/3 (pretrain) loss ") and "steps/s, ETA " in lines[0]
    assert lines[-1].startswith("step 3/3 (full) loss ") and lines[-1].endswith("ETA 0s")


def test_evaluation_counts_its_trials(dataset: Path) -> None:
    events: list[ProgressEvent] = []
    data = DataSelection(dataset=str(dataset), query='domain == "robot"')
    result = evaluate("baseline", data, EvalParams(size=(64, 48), slacks_px=(0, 2)), progress=events.append)
    trials = completed_task(events, "evaluate", 2, "trial")
    assert [e.item for e in trials[1:]] == result.trial_ids == ["r0", "r1"]
    assert sum(int(e.info["frames"]) for e in trials[1:]) == result.frames  # type: ignore[call-overload]
