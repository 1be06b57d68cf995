"""Batch ingest: parallel workers, Dask, failure reports, keep-going, resume, kill -9."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zarr
from click.testing import CliRunner

import uwlpd
from uwlpd.cli.main import cli
from uwlpd.errors import IngestError
from uwlpd.ingest.batch import IngestOptions, ingest
from uwlpd.store.validate import validate_dataset


def trial_id(recording: Path) -> str:
    return recording.name


def broken_copy(recording: Path, tmp: Path) -> Path:
    """A copy of a recording whose MCAP file is cut in half."""
    bad = tmp / "broken" / recording.name.replace("0000", "9999")
    shutil.copytree(recording, bad)
    (bad / "trial.yaml").write_text((bad / "trial.yaml").read_text().replace(recording.name, bad.name))
    for mcap in bad.glob("*.mcap"):
        data = mcap.read_bytes()
        mcap.write_bytes(data[: len(data) // 2])
    return bad


def test_ingest_writes_labelled_trials(recordings: list[Path], calibration: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds.zarr"
    report = ingest([str(p) for p in recordings[:2]], str(calibration), str(out))
    assert [o.status for o in report.outcomes] == ["written", "written"]
    with uwlpd.open_dataset(out) as ds:
        assert ds.trial_ids == sorted(trial_id(p) for p in recordings[:2])
        assert ds.calibration_ids == ["truth"] and ds.catalog_is_current()
        trial = ds.trials[trial_id(recordings[0])]
        meta = trial.meta
        assert meta.calibration_id == "truth" and meta.quality is not None and meta.provenance is not None
        assert meta.quality.frames == len(trial) and meta.provenance.groundtruth["threshold"] == 0.6
        assert meta.provenance.steps == ["register", "normalize", "threshold", "parallax", "table", "depth_filter"]
        assert {d.path for d in meta.provenance.inputs} >= {f"{trial_id(recordings[0])}.mcap", "trial.yaml"}
        assert trial.labels.liquid[:].any() and trial.color.shape[1:] == (120, 160, 3)
        assert trial.thermal.shape[1:] == (128, 160)
        # The frame index carries the sync step's per-frame residuals: none missing, worst = quality's.
        first = ds.frames.query(f'trial_id == "{trial_id(recordings[0])}"')
        for name, worst in (("depth_residual_ns", meta.quality.max_residual_depth_ns),
                            ("thermal_residual_ns", meta.quality.max_residual_thermal_ns)):
            column = ds.frames.column(name)
            assert column.null is None or not column.null.any()
            assert int(column.values[first.rows].max()) == worst and int(column.values.min()) >= 0
    assert validate_dataset(str(out)).ok


def test_two_workers_and_dask_give_the_same_dataset(recordings: list[Path], calibration: Path, tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    paths = [str(p) for p in recordings]
    ingest(paths, str(calibration), str(tmp_path / "local.zarr"), IngestOptions(workers=2))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        ingest(paths, str(calibration), str(tmp_path / "dask.zarr"), IngestOptions(scheduler=cluster.scheduler_address))
    with uwlpd.open_dataset(tmp_path / "local.zarr") as a, uwlpd.open_dataset(tmp_path / "dask.zarr") as b:
        assert a.trial_ids == b.trial_ids == sorted(trial_id(p) for p in recordings)
        for tid in a.trial_ids:
            np.testing.assert_array_equal(a.trials[tid].labels.liquid[:], b.trials[tid].labels.liquid[:])
        assert a.catalog_is_current() and b.catalog_is_current()


def test_keep_going_reports_the_bad_recording(recordings: list[Path], calibration: Path, tmp_path: Path) -> None:
    bad = broken_copy(recordings[0], tmp_path)
    out = tmp_path / "ds.zarr"
    paths = [str(recordings[1]), str(bad), str(recordings[2])]
    with pytest.raises(IngestError) as err:
        ingest(paths, str(calibration), str(out), IngestOptions(keep_going=True))
    report = err.value.report  # type: ignore[attr-defined]
    assert [o.status for o in report.outcomes] == ["written", "failed", "written"]
    assert "CorruptRecordingError" in report.failed[0].error and bad.name in report.failed[0].error
    assert f"FAILED {bad}" in str(err.value)
    with uwlpd.open_dataset(out) as ds:
        assert ds.trial_ids == sorted([trial_id(recordings[1]), trial_id(recordings[2])])


def test_without_keep_going_the_run_stops(recordings: list[Path], calibration: Path, tmp_path: Path) -> None:
    bad = broken_copy(recordings[0], tmp_path)
    out = tmp_path / "ds.zarr"
    with pytest.raises(IngestError):
        ingest([str(bad), str(recordings[1])], str(calibration), str(out))
    assert not out.exists()  # nothing was ingested, so the run leaves no (empty) dataset behind
    assert not [n for n in os.listdir(tmp_path) if n.startswith(".")]
    good = ingest([str(recordings[1])], str(calibration), str(out))
    with pytest.raises(IngestError):
        ingest([str(bad), str(recordings[2])], str(calibration), str(out))
    with uwlpd.open_dataset(out) as ds:  # a dataset the run did not create stays, as it was
        assert ds.trial_ids == [o.trial_id for o in good.written]
    assert validate_dataset(str(out)).ok


def test_resume_skips_finished_and_existing_is_an_error(
    recordings: list[Path], calibration: Path, tmp_path: Path
) -> None:
    out = tmp_path / "ds.zarr"
    paths = [str(p) for p in recordings[:3]]
    ingest(paths[:1], str(calibration), str(out))
    zarr.open_group(out / "trials" / ".partial-left-over-abc", mode="w", attributes={"complete": False})
    with pytest.raises(IngestError, match="TrialExistsError"):
        ingest(paths[:2], str(calibration), str(out))
    report = ingest(paths, str(calibration), str(out), IngestOptions(resume=True))
    assert [o.status for o in report.outcomes] == ["skipped", "written", "written"]
    assert not (out / "trials" / ".partial-left-over-abc").exists()


def test_hdf5_output(recordings: list[Path], calibration: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds.h5"
    ingest([str(p) for p in recordings[:2]], str(calibration), str(out), IngestOptions(workers=2))
    ingest([str(p) for p in recordings[:3]], str(calibration), str(out), IngestOptions(resume=True))
    with uwlpd.open_dataset(out) as ds:
        assert ds.format == "hdf5" and len(ds.trial_ids) == 3 and ds.calibration_ids == ["truth"]
    assert sorted(os.listdir(tmp_path)) == ["ds.h5"]


def test_cli_ingest_and_show(recordings: list[Path], calibration: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds.zarr"
    runner = CliRunner()
    args = ["ingest", *map(str, recordings[:2]), "--calibration", str(calibration), "-o", str(out)]
    result = runner.invoke(cli, args)
    assert result.exit_code == 0, result.output
    assert "2 written, 0 skipped, 0 failed" in result.stdout
    png = tmp_path / "show.png"
    shown = runner.invoke(cli, ["show", str(out), trial_id(recordings[0]), "--frame", "-1", "-o", str(png)])
    assert shown.exit_code == 0 and png.stat().st_size > 2000
    failed = runner.invoke(cli, ["ingest", str(tmp_path), "--calibration", str(calibration), "-o", str(out)])
    assert failed.exit_code == 1 and "error:" in failed.stderr and "Traceback" not in failed.output


def test_kill_9_leaves_a_valid_dataset(recordings: list[Path], calibration: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds.zarr"
    many = [str(p) for p in recordings] * 1
    command = [sys.executable, "-m", "uwlpd.cli", "ingest", *many, "--calibration", str(calibration), "-o", str(out)]
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    trials = out / "trials"
    while time.monotonic() < deadline:
        done = [n for n in os.listdir(trials) if (trials / n).is_dir()] if trials.is_dir() else []
        if any(not n.startswith(".") for n in done) and any(n.startswith(".partial") for n in done):
            break
        if proc.poll() is not None:
            break
        time.sleep(0.01)
    assert proc.poll() is None, "the ingest finished before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    with uwlpd.open_dataset(out) as ds:
        assert 0 < len(ds.trial_ids) < len(recordings)  # killed in the middle
    assert validate_dataset(str(out)).ok
    report = ingest(many, str(calibration), str(out), IngestOptions(resume=True))
    assert {o.status for o in report.outcomes} <= {"skipped", "written"}
    with uwlpd.open_dataset(out) as ds:
        assert len(ds.trial_ids) == len(recordings) and ds.catalog_is_current()
