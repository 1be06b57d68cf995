"""docs/training.md's recipe runs as written (small sizes appended) and makes the run directory it describes."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from tests.docs.markdown import commands, find, runs
from tests.docs.shell import expanded, uwlpd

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
                return [*args, "--steps", "3", "--workers", "0"]
            return [*args, *extra]
    return args


RECIPE = "uwlpd synth robot raw/train"
LAYOUT = "RUN_DIR/"


@runs(("docs/training.md", RECIPE), ("docs/training.md", LAYOUT))
@pytest.mark.slow
def test_the_training_recipe_runs_and_evaluates_on_held_out_targets(tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    torch = pytest.importorskip("torch")
    monkeypatch.chdir(tmp_path)
    cmds = commands(find("docs/training.md", RECIPE).text)
    assert [c[:2] for c in cmds][:2] == [["uwlpd", "synth"]] * 2 and all(c[0] == "uwlpd" for c in cmds)
    for raw in cmds:
        uwlpd(_quick(expanded(raw)))  # globs expand against what the earlier commands made
    unseen = {"blue_bowl", "tan_bowl", "gold_mug", "teal_mug"}
    import uwlpd as lib

    with lib.open_dataset("ds.zarr") as ds:
        targets = {str(r["trial_id"]): r["target"] for r in ds.catalog.rows}
    held_out = sorted(t for t, target in targets.items() if target in unseen)
    assert len(targets) == 12 and len(held_out) == 4, targets
    for name in ("lstm", "baseline"):
        summary = json.loads((tmp_path / "eval" / name / "auc.json").read_text())
        assert sorted(summary["trials"]) == held_out and summary["frames"] > 0 and summary["true_px"] > 0
    _check_run_dir(tmp_path / "runs" / "lstm", find("docs/training.md", LAYOUT).text, torch)


def _check_run_dir(run: Path, layout: str, torch: object) -> None:
    """The run directory holds what the layout block lists, checkpoints with the keys it names."""
    names = re.findall(r"^\s+([\w.-]+/?)\s", layout, flags=re.M)
    assert names == ["run.json", "metrics.jsonl", "checkpoints/", "step-00001000.pt"], names
    assert (run / "run.json").is_file() and (run / "metrics.jsonl").is_file()
    meta = json.loads((run / "run.json").read_text())
    for key in ("uwlpd_version", "created", "params", "data", "trial_ids", "model"):
        assert key in meta, (key, sorted(meta))
    assert "loader" in meta["params"]
    checkpoints = sorted((run / "checkpoints").glob("step-*.pt"))
    assert checkpoints and all(re.fullmatch(r"step-\d{8}\.pt", c.name) for c in checkpoints), checkpoints
    shown = set(re.findall(r'"(\w+)"', layout.split("step-00001000.pt")[1]))
    stored = torch.load(checkpoints[-1], weights_only=True)  # type: ignore[attr-defined]
    assert set(stored) == shown, (sorted(stored), sorted(shown))
