"""kill -9 of a whole ``uwlpd ingest`` (1 and 2 workers, Zarr and HDF5) at seeded moments: what is
left validates, ``--resume`` brings every trial back exactly once with the labels of a run nobody
killed, and nothing is left over."""

from __future__ import annotations

import contextlib
import os
import random
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

import uwlpd
from uwlpd.ingest.batch import IngestOptions, ingest
from uwlpd.store.validate import validate_dataset

from ..ingest.conftest import truth_calibration, write_trials
from .store_helpers import hidden_entries, start

SEED = 11
TRIALS = 5
CASES = [(".zarr", 1), (".zarr", 2), (".h5", 1), (".h5", 2), (".zarr", 2), (".h5", 2)]


@pytest.fixture(scope="module")
def raw(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[Path], Path]:
    recordings = write_trials(tmp_path_factory.mktemp("raw"), TRIALS, seed=SEED)
    return recordings, truth_calibration(recordings[0], tmp_path_factory.mktemp("cal") / "calib.json")


def written_so_far(root: Path) -> int:
    """Trial entries (finished or being written) of the run writing under ``root``: the Zarr
    dataset's ``trials/``, or that of an HDF5 run's Zarr stage beside its file. The run renames
    entries as it goes, so a folder that vanishes while it is listed counts as empty."""
    count = 0
    for trials in [*root.glob("*.zarr/trials"), *root.glob(".*/stage.zarr/trials")]:
        with contextlib.suppress(FileNotFoundError):
            count += len(os.listdir(trials))
    return count


def kill_at_a_seeded_moment(proc: subprocess.Popen[str], root: Path, rng: random.Random,
                            timeout_s: float = 120.0) -> bool:
    """Wait until the run has begun writing its ``k``-th trial entry (``k`` seeded), wait a seeded
    moment more, kill -9 its process group. Returns whether it was still running when killed."""
    k, extra_s = rng.randint(1, TRIALS - 1), rng.uniform(0.0, 0.3)
    deadline = time.monotonic() + timeout_s
    while proc.poll() is None and written_so_far(root) < k and time.monotonic() < deadline:
        time.sleep(0.005)
    time.sleep(extra_s)
    running = proc.poll() is None
    if running:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    return running


def test_killed_ingests_resume_to_the_clean_result(raw: tuple[list[Path], Path], tmp_path: Path) -> None:
    recordings, calibration = raw
    clean_out = tmp_path / "clean" / "ds.zarr"
    ingest([str(p) for p in recordings], str(calibration), str(clean_out))
    with uwlpd.open_dataset(clean_out) as ds:
        clean = {tid: np.asarray(ds.trials[tid].labels.liquid[:]) for tid in ds.trial_ids}
    rng = random.Random(SEED)
    killed_mid_run = 0
    for case, (suffix, workers) in enumerate(CASES):
        root = tmp_path / f"case{case}"
        root.mkdir()
        out = root / f"ds{suffix}"
        proc = start("ingest", *map(str, recordings), "--calibration", str(calibration), "-o", str(out),
                     "--workers", str(workers))
        killed_mid_run += kill_at_a_seeded_moment(proc, root, rng)
        if out.exists():  # whatever the kill left is a valid dataset of finished trials
            report = validate_dataset(str(out))
            assert report.ok, (case, report.problems)
        rerun = ingest([str(p) for p in recordings], str(calibration), str(out),
                       IngestOptions(resume=True, workers=workers))
        assert {o.status for o in rerun.outcomes} <= {"skipped", "written"}, case
        assert validate_dataset(str(out), deep=True).ok, case
        with uwlpd.open_dataset(out) as ds:
            assert sorted(ds.trial_ids) == sorted(clean), case  # every trial exactly once
            for tid, labels in clean.items():
                np.testing.assert_array_equal(np.asarray(ds.trials[tid].labels.liquid[:]), labels)
        assert hidden_entries(root) == [], f"case {case}: a leftover of the killed run survived the rerun"
    assert killed_mid_run >= len(CASES) - 1, f"only {killed_mid_run} of {len(CASES)} runs were killed mid-run"
