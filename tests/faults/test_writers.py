"""Two writers at once: every run writes its trials or fails with the lock message; nothing is lost.

Writers are ``uwlpd ingest`` subprocesses started together on the same dataset (Zarr and HDF5, a
new and an existing one). ``tools/fault_writers.py`` runs the same race many times.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

import uwlpd
from uwlpd.errors import DatasetLockedError
from uwlpd.ingest.batch import IngestOptions, ingest
from uwlpd.store import layout
from uwlpd.store.validate import validate_dataset

from ..ingest.conftest import truth_calibration, write_trials
from .store_helpers import LOCK_MESSAGE, hidden_entries, start


@pytest.fixture(scope="module")
def raw(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[Path], Path]:
    recordings = write_trials(tmp_path_factory.mktemp("raw"), 4)
    return recordings, truth_calibration(recordings[0], tmp_path_factory.mktemp("cal") / "calib.json")


def race(out: Path, groups: list[list[Path]], calibration: Path, *extra: str) -> list[tuple[int, str, list[str]]]:
    """Start one ``uwlpd ingest`` per group at once; ``(exit code, stderr, trial ids)`` of each."""
    procs = [start("ingest", *map(str, g), "--calibration", str(calibration), "-o", str(out), *extra) for g in groups]
    results = []
    for proc, group in zip(procs, groups, strict=True):
        _, err = proc.communicate(timeout=300)
        results.append((proc.returncode, err, [p.name for p in group]))
    return results


def check_race(out: Path, before: list[str], results: list[tuple[int, str, list[str]]]) -> list[str]:
    """Each run wrote all its trials or failed with the lock message; the dataset holds exactly those."""
    expected = set(before)
    for code, err, ids in results:
        assert "Traceback" not in err, err
        if code == 0:
            expected |= set(ids)
        else:
            assert code == 1 and LOCK_MESSAGE in err, err
    assert any(code == 0 for code, _, _ in results)
    report = validate_dataset(str(out), deep=True)
    assert report.ok, report.problems
    with uwlpd.open_dataset(out) as ds:
        assert set(ds.trial_ids) == expected
        for tid in ds.trial_ids:
            trial = ds.trials[tid]
            assert trial.meta.quality is not None and len(trial) == trial.meta.quality.frames > 0
    assert hidden_entries(out.parent) == [] or all(n.startswith("raw") for n in hidden_entries(out.parent))
    return sorted(expected)


@pytest.mark.parametrize("existing", [False, True], ids=["new", "existing"])
@pytest.mark.parametrize("suffix", ["zarr", "h5"])
def test_two_writers_at_once(raw: tuple[list[Path], Path], tmp_path: Path, suffix: str, existing: bool) -> None:
    recordings, calibration = raw
    out = tmp_path / f"ds.{suffix}"
    before: list[str] = []
    if existing:
        ingest([str(recordings[0])], str(calibration), str(out))
        before = [recordings[0].name]
        groups = [recordings[1:3], recordings[3:]]
    else:
        groups = [recordings[:2], recordings[2:]]
    check_race(out, before, race(out, groups, calibration))
    assert sorted(os.listdir(tmp_path)) == [out.name]


def test_with_wait_both_writers_write(raw: tuple[list[Path], Path], tmp_path: Path) -> None:
    recordings, calibration = raw
    out = tmp_path / "ds.h5"
    results = race(out, [recordings[:2], recordings[2:]], calibration, "--wait", "240")
    assert [code for code, _, _ in results] == [0, 0], results
    assert check_race(out, [], results) == sorted(p.name for p in recordings)


def _writing(recordings: list[Path], calibration: Path, out: Path,
             seconds: float = 120) -> subprocess.Popen[str]:
    """A ``uwlpd ingest`` of ``recordings`` into ``out``, once it is writing its first trial."""
    trials = out / "trials"
    proc = start("ingest", *map(str, recordings), "--calibration", str(calibration), "-o", str(out))
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and proc.poll() is None:
        if trials.is_dir() and any(n.startswith(".partial") for n in os.listdir(trials)):
            return proc
        time.sleep(0.01)
    raise AssertionError(f"the writer ended (or took over {seconds} s) first: {proc.poll()}")


def test_resume_during_a_write_never_touches_the_writers_trials(raw: tuple[list[Path], Path], tmp_path: Path) -> None:
    recordings, calibration = raw
    out = tmp_path / "ds.zarr"
    lock = Path(layout.lock_path(str(out)))
    trials = out / "trials"
    writer = _writing(recordings, calibration, out)
    partials = sorted(n for n in os.listdir(trials) if n.startswith(".partial"))
    with pytest.raises(DatasetLockedError, match=f"{LOCK_MESSAGE} {writer.pid} on "):  # at once, touching nothing
        ingest([str(p) for p in recordings], str(calibration), str(out), IngestOptions(resume=True))
    assert writer.poll() is not None or all((trials / n).exists() or (trials / n[9:-13]).exists() for n in partials)
    _, werr = writer.communicate(timeout=300)
    assert writer.returncode == 0, werr
    assert not lock.exists()
    check_race(out, [], [(0, werr, [p.name for p in recordings])])


def test_lock_of_a_killed_writer_is_taken_over(raw: tuple[list[Path], Path], tmp_path: Path) -> None:
    recordings, calibration = raw
    out = tmp_path / "ds.zarr"
    lock = Path(layout.lock_path(str(out)))
    writer = _writing(recordings, calibration, out)
    os.killpg(writer.pid, signal.SIGKILL)
    writer.wait()
    assert lock.exists() and f'"pid": {writer.pid}' in lock.read_text()  # left behind, naming the dead writer
    report = ingest([str(p) for p in recordings], str(calibration), str(out), IngestOptions(resume=True))
    assert {o.status for o in report.outcomes} <= {"written", "skipped"}
    assert not lock.exists()
    check_race(out, [], [(0, "", [p.name for p in recordings])])
    assert sorted(os.listdir(tmp_path)) == ["ds.zarr"]
