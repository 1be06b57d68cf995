"""Ingest progress: one "ingest" task per run, one event per recording with its outcome."""

from __future__ import annotations

from pathlib import Path

from uwlpd.ingest.batch import IngestOptions, ingest
from uwlpd.progress import ProgressEvent

from ..progress_checks import completed_task


def test_each_recording_reports_its_outcome(recordings: list[Path], calibration: Path, tmp_path: Path) -> None:
    events: list[ProgressEvent] = []
    report = ingest([str(p) for p in recordings[:3]], str(calibration), str(tmp_path / "ds.zarr"),
                    IngestOptions(workers=2), progress=events.append)
    mine = completed_task(events, "ingest", 3, "trial")
    assert [e.info["outcome"] for e in mine[1:]] == report.outcomes
    assert sorted(e.item or "" for e in mine[1:]) == sorted(p.name for p in recordings[:3])
    assert [e.info["status"] for e in mine[1:]] == ["written"] * 3


def test_an_hdf5_resume_is_one_task(recordings: list[Path], calibration: Path, tmp_path: Path) -> None:
    """Skipped trials and those written through the HDF5 staging store count in the same task."""
    out = str(tmp_path / "ds.h5")
    ingest([str(recordings[0])], str(calibration), out)
    events: list[ProgressEvent] = []
    report = ingest([str(p) for p in recordings[:3]], str(calibration), out, IngestOptions(resume=True),
                    progress=events.append)
    mine = completed_task(events, "ingest", 3, "trial")
    assert [e.info["status"] for e in mine[1:]] == ["skipped", "written", "written"]
    assert [e.info["outcome"] for e in mine[1:]] == report.outcomes
    assert {e.task for e in events} == {"ingest"}
