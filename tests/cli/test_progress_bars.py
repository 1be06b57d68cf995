"""ProgressBars: the library's progress events as tqdm bars on stderr, only on a terminal."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from uwlpd.cli import common
from uwlpd.cli.common import ProgressBars
from uwlpd.cli.main import cli
from uwlpd.progress import ProgressTask

BAR_MARKS = ("it/s", "trial/s", "s/trial", "%|", "\r")


@pytest.fixture
def terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    """As if stderr were a terminal and -q not given."""
    monkeypatch.setattr(common, "show_progress", lambda: True)


def test_one_bar_per_task_with_its_total(terminal: None, capsys: pytest.CaptureFixture[str]) -> None:
    with ProgressBars(labels={"site": "browse"}, postfix=("loss",)) as bars:
        assert bars.enabled
        site = ProgressTask(bars, "site", 3, "trial")
        for tid in ("a", "b", "c"):
            site.advance(item=tid)
        assert "site" not in bars._bars  # a finished task's bar is closed at once
        hashing = ProgressTask(bars, "sha256", 3000, "B")
        hashing.advance(1000, "x")
        hashing.advance(2000, "y")
        train = ProgressTask(bars, "train", 4, "step", done=2)  # a resumed run starts at its step
        train.advance(loss=0.5)
        train.advance(loss=0.25)
        assert bars._bars == {}
    err = capsys.readouterr().err
    assert "browse: 100%" in err and "3/3 " in err and "site" not in err
    assert "sha256: 100%" in err and "3.00k/3.00k" in err  # bytes, scaled
    assert "train: 100%" in err and "4/4 " in err and "loss=0.2500" in err
    assert "train:  50%" in err  # drawn at its first event, from the resumed step


def test_a_task_left_open_is_closed_with_the_bars(terminal: None, capsys: pytest.CaptureFixture[str]) -> None:
    with ProgressBars() as bars:
        ingest = ProgressTask(bars, "ingest", 3, "trial")
        ingest.advance(item="t0", status="failed")  # a run that stops at its first failure
        assert set(bars._bars) == {"ingest"}
    assert bars._bars == {}
    assert "1/3 " in capsys.readouterr().err


def test_nothing_is_drawn_off_a_terminal(capsys: pytest.CaptureFixture[str]) -> None:
    with ProgressBars() as bars:  # under pytest stderr is not a terminal
        assert not bars.enabled
        counter = ProgressTask(bars, "convert", 2, "trial")
        counter.advance(item="a")
        counter.advance(item="b")
    assert capsys.readouterr().err == ""


def test_convert_draws_its_bar_on_a_terminal_only(ds: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    result = CliRunner().invoke(cli, ["convert", str(ds), str(tmp_path / "plain.h5")])
    assert result.exit_code == 0, result.output
    assert not any(mark in result.stderr for mark in BAR_MARKS), result.stderr
    monkeypatch.setattr(common, "show_progress", lambda: True)
    result = CliRunner().invoke(cli, ["convert", str(ds), str(tmp_path / "bar.h5")])
    assert result.exit_code == 0, result.output
    assert "convert: 100%" in result.stderr and "3/3 " in result.stderr, result.stderr
    assert "%|" not in result.stdout and result.stdout.startswith("converted 3 trials")
