"""The snippets and command recipes of README.md and docs/ run as written on what the demo and synth make."""

from __future__ import annotations

import glob
import json
import re
import shlex
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from uwlpd.cli.main import cli

ROOT = Path(__file__).resolve().parents[2]


def code_blocks(path: Path, lang: str = "") -> list[str]:
    """The fenced code blocks of a markdown file whose info string is ``lang``."""
    return re.findall(rf"^```{re.escape(lang)}\n(.*?)^```", path.read_text(), flags=re.S | re.M)


def commands(block: str) -> list[list[str]]:
    """Shell commands of a block: continuation lines joined, comments dropped."""
    lines = block.replace("\\\n", " ").splitlines()
    return [words for words in (shlex.split(line, comments=True) for line in lines) if words]


def expanded(words: list[str]) -> list[str]:
    """Words with shell globs expanded (as the shell would, against the files there now)."""
    return [w for word in words for w in (sorted(glob.glob(word)) or [word] if "*" in word else [word])]


def run(args: list[str]) -> str:
    result = CliRunner().invoke(cli, args)
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    assert result.exit_code == 0, (args, result.stderr)
    return result.stdout


@pytest.mark.slow
def test_the_readme_python_snippet_runs_on_the_demo_dataset(tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    from uwlpd.demo import run_demo

    run_demo(str(tmp_path / "uwlpd-demo"), frames=30, workers=1)  # the demo's trials, fewer frames
    monkeypatch.chdir(tmp_path)
    (snippet,) = code_blocks(ROOT / "README.md", "python")
    names: dict[str, object] = {}
    exec(compile(snippet, "README.md", "exec"), names)
    assert names["ids"] == ["synth-0000-0001"]
    frames, mask = names["frames"], names["mask"]
    assert isinstance(frames, np.ndarray) and frames.shape[0] == 10 and frames.shape[-1] == 3
    assert isinstance(mask, np.ndarray) and mask.shape == frames.shape[1:3]


# Small sizes and step counts appended to each command of the recipe (click takes the last value).
QUICK = {
    ("synth", "robot"): ["--frames", "12", "--scale", "0.25", "--workers", "1"],
    ("synth", "calibration"): ["--scale", "0.25", "--poses", "6"],
    ("precompute", "flow"): ["--size", "64x48"],
    ("train",): ["--steps", "2", "--pretrain-steps", "1", "--size", "64x48", "--crop", "32", "--batch-size", "1",
                 "--unroll", "4", "--workers", "0", "--threads", "2"],
    ("evaluate",): ["--size", "64x48", "--slack", "0,2"],
}


def _quick(args: list[str]) -> list[str]:
    for prefix, extra in QUICK.items():
        if tuple(args[1:1 + len(prefix)]) == prefix:
            if prefix == ("train",) and "--resume" in args:
                return [*args[1:], "--steps", "3", "--workers", "0"]
            return [*args[1:], *extra]
    return args[1:]


@pytest.mark.slow
def test_the_training_recipe_runs_and_evaluates_on_held_out_targets(tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("torch")
    monkeypatch.chdir(tmp_path)
    block = code_blocks(ROOT / "docs" / "training.md")[0]
    cmds = commands(block)
    assert [c[:2] for c in cmds][:2] == [["uwlpd", "synth"]] * 2 and all(c[0] == "uwlpd" for c in cmds)
    for raw in cmds:
        run(_quick(expanded(raw)))  # globs expand against what the earlier commands made
    unseen = {"blue_bowl", "tan_bowl", "gold_mug", "teal_mug"}
    import uwlpd

    with uwlpd.open_dataset("ds.zarr") as ds:
        targets = {str(r["trial_id"]): r["target"] for r in ds.catalog.rows}
    held_out = sorted(t for t, target in targets.items() if target in unseen)
    assert len(targets) == 12 and len(held_out) == 4, targets
    for name in ("lstm", "baseline"):
        summary = json.loads((tmp_path / "eval" / name / "auc.json").read_text())
        assert sorted(summary["trials"]) == held_out and summary["frames"] > 0 and summary["true_px"] > 0
