"""``uwlpd convert`` killed with SIGKILL at seeded moments: nothing visible, or validate says
incomplete; a rerun completes it and leaves nothing else behind."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import uwlpd
from uwlpd.cli.main import cli

from .store_helpers import make_dataset, start, tree

SEED = 11
KILLS = 3


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("src") / "src.zarr"
    make_dataset(path, 8, frames=64, height=96, width=128)
    return path


@pytest.mark.parametrize("suffix", ["zarr", "h5"])
def test_killed_convert_leaves_nothing_and_a_rerun_completes(source: Path, tmp_path: Path, suffix: str) -> None:
    dest = tmp_path / f"dest.{suffix}"
    rng = np.random.default_rng(SEED)
    runner = CliRunner()
    killed = 0
    for delay_s in rng.uniform(0.5, 4.0, KILLS):
        proc = start("convert", str(source), str(dest))
        time.sleep(delay_s)
        finished = proc.poll() is not None
        if not finished:
            os.killpg(proc.pid, signal.SIGKILL)
            killed += 1
        proc.communicate()
        checked = runner.invoke(cli, ["validate", str(dest)])
        if (finished and proc.returncode == 0) or dest.exists():
            # done, or killed after its rename into place: then it is the whole dataset
            assert checked.exit_code == 0, checked.output
            break
        # killed before the rename: nothing visible ...
        assert checked.exit_code == 1 and "no dataset at" in checked.stderr and "Traceback" not in checked.output
        # (a dead writer's lock file is not a write: the next writer takes it over and removes it)
        left = [n for n in os.listdir(tmp_path) if n.startswith(".") and not n.endswith(".uwlpd-lock")]
        if left:  # ... and what is left is reported as incomplete
            assert "interrupted write" in checked.stderr and "incomplete" in checked.stderr
    assert killed >= 1  # the seeded moments fall inside the convert
    if dest.exists():  # a convert finished: converting again is refused, the dataset is kept
        again = runner.invoke(cli, ["convert", str(source), str(dest)])
        assert again.exit_code == 1 and "already exists" in again.stderr
    else:
        rerun = runner.invoke(cli, ["convert", str(source), str(dest)])
        assert rerun.exit_code == 0, rerun.output
    assert os.listdir(tmp_path) == [dest.name]  # no leftover of any kind
    assert not [p for p in tree(dest.parent) if Path(p).name.startswith(".")], tree(dest.parent)
    assert runner.invoke(cli, ["validate", str(dest), "--deep"]).exit_code == 0
    with uwlpd.open_dataset(source) as a, uwlpd.open_dataset(dest) as b:
        assert a.trial_ids == b.trial_ids
        for tid in a.trial_ids:
            np.testing.assert_array_equal(a.trials[tid].color[:], b.trials[tid].color[:])
            np.testing.assert_array_equal(a.trials[tid].labels.liquid[:], b.trials[tid].labels.liquid[:])
