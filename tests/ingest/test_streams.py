"""Ingest and the streams of a recording: ROS 1 messages in MCAP, missing and unreadable streams."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from tests.ingest.conftest import truth_calibration, write_trials
from tests.recordings import (
    DEPTH_TOPIC,
    T0_NS,
    compressed,
    default_streams,
    ros1_records,
    write_mcap,
    write_raw_mcap,
)
from tests.recordings.test_unreadable import FOREIGN
from uwlpd.calib.calibrate import load_calibration
from uwlpd.cli.main import cli
from uwlpd.errors import MissingStreamError
from uwlpd.ingest.trial import convert_recording


def test_a_ros1_mcap_trial_ingests_to_the_labels_of_its_cdr_twin(tmp_path: Path) -> None:
    (cdr,) = write_trials(tmp_path / "cdr", 1, fmt="mcap")
    (ros1,) = write_trials(tmp_path / "ros1", 1, fmt="mcap-ros1")
    calibration = load_calibration(str(truth_calibration(cdr, tmp_path / "calib.json"))).meta
    a, b = convert_recording(str(cdr), calibration), convert_recording(str(ros1), calibration)
    assert set(a.arrays) == set(b.arrays) == {"time_ns", "color", "depth", "thermal", "labels/liquid", "labels/valid",
                                              "sync/depth_residual_ns", "sync/thermal_residual_ns"}
    for name in a.arrays:
        np.testing.assert_array_equal(np.asarray(a.arrays[name]), np.asarray(b.arrays[name]), err_msg=name)
    assert np.asarray(a.arrays["labels/liquid"]).any()  # a trial with liquid, not two empty label sets
    assert a.meta.quality == b.meta.quality
    assert a.meta.model_dump(exclude={"provenance"}) == b.meta.model_dump(exclude={"provenance"})


@pytest.fixture
def color_only(tmp_path: Path) -> Path:
    return write_mcap(tmp_path / "color-only.mcap", default_streams(("color",)))


def test_ingest_of_a_color_only_recording_names_the_missing_streams(color_only: Path, calibration: Path) -> None:
    meta = load_calibration(str(calibration)).meta
    with pytest.raises(MissingStreamError, match=f"{color_only}: no depth or thermal stream; streams present: color"):
        convert_recording(str(color_only), meta)


def _ingest(recording: Path, calibration: Path, out: Path) -> tuple[int, str]:
    result = CliRunner().invoke(cli, ["ingest", str(recording), "--calibration", str(calibration), "-o", str(out)])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return result.exit_code, result.output


def _unreadable(tmp_path: Path, kind: str) -> tuple[Path, list[str]]:
    """A recording with an unreadable image topic, and what the error must say."""
    path = tmp_path / f"{kind}.mcap"
    if kind == "h264":
        write_mcap(path, [*default_streams(("color", "thermal")),
                          compressed(DEPTH_TOPIC, T0_NS, "h264", b"\x00\x00\x00\x01\x67")])
        return path, [DEPTH_TOPIC, "CompressedImage 'h264'", "compressed format 'h264' is not supported"]
    write_raw_mcap(path, [*ros1_records(default_streams(("color", "thermal"))), FOREIGN[kind]])
    return path, [DEPTH_TOPIC, f"message encoding {kind}", f"message encoding '{kind}' is not read"]


@pytest.mark.parametrize("kind", ["json", "protobuf", "h264"])
def test_the_cli_names_an_unreadable_depth_topic(tmp_path: Path, calibration: Path, kind: str) -> None:
    path, expected = _unreadable(tmp_path, kind)
    code, out = _ingest(path, calibration, tmp_path / "ds.zarr")
    assert code == 1, out
    assert "MissingStreamError" in out and "no depth stream" in out
    for text in expected:
        assert text in out
    assert "Traceback" not in out


def test_the_cli_names_missing_streams(color_only: Path, calibration: Path, tmp_path: Path) -> None:
    code, out = _ingest(color_only, calibration, tmp_path / "ds.zarr")
    assert code == 1, out
    assert "no depth or thermal stream" in out and "Traceback" not in out
