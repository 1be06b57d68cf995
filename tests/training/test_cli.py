"""``uwlpd train`` and ``uwlpd evaluate`` from the command line."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from uwlpd.cli.main import cli
from uwlpd.training import RunDir, read_metrics


def run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(cli, list(args))
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return result.exit_code, result.stdout, result.stderr


FAST = ("--size", "64x48", "--workers", "0", "--threads", "2", "--log-every", "1")


def test_train_lowers_the_loss_and_resumes(dataset: Path, tmp_path: Path) -> None:
    out = str(tmp_path / "run")
    # The whole selection (12 frames) is one batch, so each step sees the same data; lr 1e-3
    # so that a dozen steps move a fresh network (the recipe's 1e-4 needs far more).
    args = ("train", str(dataset), "-o", out, "--query", 'domain == "robot"', "--model", "fcn",
            "--inputs", "gray+flow", "--batch-size", "12", "--lr", "1e-3", "--pretrain-steps", "0", *FAST)
    code, stdout, _ = run(*args, "--steps", "10", "--device", "cpu")
    assert code == 0 and "steps 0 -> 10" in stdout
    losses = [r["loss"] for r in read_metrics(RunDir(out))]
    assert len(losses) == 10 and losses[-1] < 0.7 * losses[0], losses
    code, stdout, _ = run(*args, "--steps", "11", "--resume")  # the device may change on resume (auto)
    assert code == 0 and "steps 10 -> 11" in stdout


def test_evaluate_writes_curves_for_a_run_and_the_baseline(dataset: Path, tmp_path: Path) -> None:
    out = str(tmp_path / "run")
    code, _, _ = run("train", str(dataset), "-o", out, "--pretrain-steps", "1", "--steps", "1",
                     "--crop", "32", "--batch-size", "2", *FAST)
    assert code == 0
    for source, name in ((out, "fcn gray+flow"), ("baseline", "baseline")):
        ev = tmp_path / f"ev-{Path(source).name}"
        code, stdout, _ = run("evaluate", source, str(dataset), "-o", str(ev), "--query", 'domain == "robot"',
                              "--slack", "0,2", "--size", "64x48")
        assert code == 0 and name in stdout and "slack  2 px  AUC" in stdout
        summary = json.loads((ev / "auc.json").read_text())
        assert set(summary["auc"]) == {"0", "2"} and summary["frames"] == 12 and summary["size"] == [64, 48]
        assert (ev / "pr.png").stat().st_size > 0
        assert (ev / "pr.csv").read_text().splitlines()[0] == "slack_px,threshold,precision,recall"


def test_user_errors_are_one_line(dataset: Path, tmp_path: Path) -> None:
    cases = [
        ("train", str(dataset), "-o", str(tmp_path / "r"), "--inputs", "depth"),
        ("train", str(dataset), "-o", str(tmp_path / "r"), "--query", "fill > 1000", *FAST),
        ("train", str(dataset), "-o", str(tmp_path / "r"), "--split", "test", *FAST),
        ("evaluate", str(tmp_path), str(dataset), "-o", str(tmp_path / "e")),
        ("evaluate", "baseline", str(dataset), "-o", str(tmp_path / "e"), "--slack", "1,x"),
        ("train", str(dataset), "-o", str(tmp_path / "r"), "--device", "quantum", *FAST),
        ("train", str(dataset), "-o", str(tmp_path / "r"), "--device", "cuda:99", *FAST),
    ]
    for args in cases:
        code, _, stderr = run(*args)
        assert code == 1 and stderr.startswith("error: ") and "Traceback" not in stderr, (args, stderr)
