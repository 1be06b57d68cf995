"""``uwlpd train`` and ``uwlpd evaluate`` from the command line."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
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
    # Resume needs no option but the run directory: the rest comes from run.json.
    code, stdout, _ = run("train", "-o", out, "--steps", "12", "--resume")
    assert code == 0 and "steps 11 -> 12" in stdout
    stored = RunDir(out).read_info()
    assert stored.params.lr == 1e-3 and stored.params.batch_size == 12 and stored.data.query == 'domain == "robot"'


def test_resume_refuses_a_changed_option_naming_its_flag(dataset: Path, tmp_path: Path) -> None:
    out = str(tmp_path / "run")
    code, _, _ = run("train", str(dataset), "-o", out, "--pretrain-steps", "0", "--steps", "1", "--batch-size", "2",
                     *FAST)
    assert code == 0
    for extra, flag in ((("--lr", "0.5"), "--lr 0.0001 -> 0.5"), (("--crop", "40"), "--crop 160 -> 40"),
                        (("--query", "fill > 1"), "--query (not set) -> 'fill > 1'"),
                        ((str(tmp_path / "other.zarr"),), "DATASET")):
        code, _, stderr = run("train", "-o", out, "--steps", "2", "--resume", *extra)
        assert code == 1 and flag in stderr and "Traceback" not in stderr, (extra, stderr)
    code, _, stderr = run("train", "-o", str(tmp_path / "new"))
    assert code == 2 and "DATASET" in stderr
    code, _, stderr = run("train", "-o", str(tmp_path / "missing"), "--resume")
    assert code == 1 and "not a run directory" in stderr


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


def test_evaluate_checks_the_selection_before_loading_the_model(dataset: Path, tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    import uwlpd.training.runner as runner

    def never(*args: object, **kwargs: object) -> None:
        raise AssertionError("the model was loaded for a selection of no trials")

    monkeypatch.setattr(runner, "load_predictor", never)
    code, _, stderr = run("evaluate", "baseline", str(dataset), "-o", str(tmp_path / "e"), "--query", "fill > 1000")
    assert code == 1 and "no trials selected" in stderr and "'fill > 1000'" in stderr, stderr
    assert not (tmp_path / "e").exists()


def _wait_for(path: Path, proc: subprocess.Popen[bytes], timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        assert proc.poll() is None, "training ended before it was signalled"
        assert time.monotonic() < deadline, f"{path} never appeared"
        time.sleep(0.05)


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "code", "workers"), [(signal.SIGTERM, 143, "0"), (signal.SIGINT, 130, "2")])
def test_a_signal_saves_a_checkpoint_and_resume_continues(dataset: Path, tmp_path: Path, sig: signal.Signals,
                                                          code: int, workers: str) -> None:
    out = tmp_path / "run"
    args = [sys.executable, "-m", "uwlpd.cli", "train", str(dataset), "-o", str(out), "--pretrain-steps", "0",
            "--steps", "100000", "--batch-size", "2", "--checkpoint-every", "1000", "--size", "64x48",
            "--threads", "1", "--log-every", "1", "--workers", workers]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        _wait_for(out / "metrics.jsonl", proc)
        time.sleep(0.5)
        os.killpg(proc.pid, sig)  # the whole group, as a terminal's Ctrl-C does: DataLoader workers too
        _, stderr_bytes = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    stderr = stderr_bytes.decode()
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr and f"{sig.name} stopped training" in stderr
    assert f"continue with: uwlpd train -o {out} --resume" in stderr
    steps = RunDir(out).checkpoint_steps()
    assert len(steps) == 1 and 0 < steps[0] < 1000, steps
    # The two lines docs/training.md shows ("Stopping"), with this run's step and checkpoint.
    where = re.escape(str(out))
    stopped = re.search(rf"^{sig.name} stopped training of {where} at step (\d+) of 100000; checkpoint "
                        rf"{where}/checkpoints/step-(\d{{8}})\.pt written\ncontinue with: uwlpd train -o {where} "
                        r"--resume$", stderr, flags=re.M)
    assert stopped and int(stopped[1]) == int(stopped[2]) == steps[0], stderr
    # The checkpoint is the last finished step: the metrics log reaches exactly it.
    assert max(int(r["step"]) for r in read_metrics(RunDir(out))) == steps[0]
    # Not a terminal: the progress went to the log as lines (the first logged line at least).
    line = r"INFO uwlpd.training.loop: step 1/100000 \(full\) loss \d+\.\d+, [\d.]+ steps/s, ETA "
    assert re.search(line, stderr), stderr
    code_, stdout, _ = run("train", "-o", str(out), "--steps", str(steps[0] + 1), "--resume", "--workers", "0")
    assert code_ == 0 and f"steps {steps[0]} -> {steps[0] + 1}" in stdout


OLD_FLAT_PARAMS = {
    "model": "fcn", "inputs": "gray+flow", "fusion": "early", "target": "liquid", "size": [64, 48], "crop_px": 160,
    "pretrain_steps": 0, "steps": 1, "batch_size": 2, "lr": 0.0001, "not_liquid_weight": 0.1, "window": 32,
    "unroll": 32, "stride": None, "seed": 0, "workers": 0, "threads": 2, "checkpoint_every": 1000,
    "keep_checkpoints": 3, "log_every": 1, "init_from": None, "device": "auto",
}
"""``params`` of a run.json written before the loader options were nested under ``loader``."""


def test_a_run_json_of_the_old_flat_shape_reads_and_resumes(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    code, _, _ = run("train", str(dataset), "-o", str(out), "--pretrain-steps", "0", "--steps", "1", "--batch-size",
                     "2", *FAST)
    assert code == 0
    stored = json.loads((out / "run.json").read_text())
    assert stored["params"]["loader"]["label"] == "liquid" and "target" not in stored["params"]
    stored["params"] = OLD_FLAT_PARAMS
    (out / "run.json").write_text(json.dumps(stored))
    params = RunDir(out).read_info().params
    assert (params.loader.inputs, params.loader.label, params.loader.size, params.loader.crop_px) == (
        "gray+flow", "liquid", (64, 48), 160)
    code, _, stderr = run("train", "-o", str(out), "--steps", "2", "--resume", "--size", "32x24")
    assert code == 1 and "--size (64, 48) -> (32, 24)" in stderr, stderr
    code, stdout, _ = run("train", "-o", str(out), "--steps", "2", "--resume", "--target", "liquid")
    assert code == 0 and "steps 1 -> 2" in stdout
    rewritten = json.loads((out / "run.json").read_text())["params"]
    assert rewritten["loader"]["size"] == [64, 48] and "inputs" not in rewritten


def test_ignore_invalid_is_an_option_kept_in_the_run(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    args = ("train", str(dataset), "-o", str(out), "--query", 'domain == "robot"', "--pretrain-steps", "0",
            "--batch-size", "2", *FAST)
    code, _, _ = run(*args, "--steps", "1", "--ignore-invalid")
    assert code == 0 and RunDir(out).read_info().params.loader.ignore_invalid is True
    code, stdout, _ = run("train", "-o", str(out), "--steps", "2", "--resume")  # kept, not reset by its absence
    assert code == 0 and "steps 1 -> 2" in stdout and RunDir(out).read_info().params.loader.ignore_invalid
    code, _, stderr = run("train", str(dataset), "-o", str(tmp_path / "sim"), "--query", 'domain == "sim"',
                          "--steps", "1", "--pretrain-steps", "0", "--ignore-invalid", *FAST)
    assert code == 1 and "labels/valid" in stderr and "Traceback" not in stderr, stderr
