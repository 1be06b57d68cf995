"""Radiometry at ingest: trial.yaml vs --thermal-radiometry, what is recorded, 8-bit thermal, real raw counts."""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

import uwlpd
from uwlpd.calib.calibrate import load_calibration
from uwlpd.cli.main import cli
from uwlpd.errors import RadiometryError, ThermalBitDepthError
from uwlpd.ingest.trial import check_bit_depth, convert_recording
from uwlpd.meta.radiometry import CENTIKELVIN, PRESETS, RELATIVE
from uwlpd.recordings import open_recording
from uwlpd.store import layout
from uwlpd.store.examples import robot_arrays, robot_meta
from uwlpd.store.validate import validate_dataset
from uwlpd.synth.robot import random_trial_params, write_robot_trial

from ..conftest import SHARED_DATA
from .conftest import FRAMES, SCALE, truth_calibration

OPTRIS = SHARED_DATA / "thermal-optris-raw16"


def with_sidecar(recording: Path, tmp: Path, **fields: object) -> Path:
    """A copy of ``recording`` whose trial.yaml has ``fields`` added."""
    copy = tmp / recording.name
    shutil.copytree(recording, copy)
    sidecar = yaml.safe_load((copy / "trial.yaml").read_text())
    (copy / "trial.yaml").write_text(yaml.safe_dump({**sidecar, **fields}))
    return copy


def test_default_is_centikelvin_and_recorded(recordings: list[Path], calibration: Path) -> None:
    meta = load_calibration(str(calibration)).meta
    converted = convert_recording(str(recordings[0]), meta)
    assert converted.meta.thermal_radiometry == CENTIKELVIN
    assert converted.meta.provenance is not None
    assert converted.meta.provenance.groundtruth["thermal_radiometry"] == "linear:0.01,0.0"


@pytest.mark.parametrize(("value", "expected"), [
    ("decikelvin", PRESETS["decikelvin"]),
    ("linear:0.04,5", uwlpd.ThermalRadiometry(scale_k_per_count=0.04, offset_k=5.0)),
    ({"kind": "relative"}, RELATIVE),
    ({"scale_k_per_count": 0.1, "offset_k": 173.15}, PRESETS["optris-ros"]),
])
def test_trial_yaml_chooses_the_profile(recordings: list[Path], calibration: Path, tmp_path: Path,
                                        value: object, expected: uwlpd.ThermalRadiometry) -> None:
    meta = load_calibration(str(calibration)).meta
    converted = convert_recording(str(with_sidecar(recordings[0], tmp_path, thermal_radiometry=value)), meta)
    assert converted.meta.thermal_radiometry == expected
    assert converted.meta.provenance is not None
    assert converted.meta.provenance.groundtruth["thermal_radiometry"] == expected.as_text()


def test_the_option_overrides_trial_yaml(recordings: list[Path], calibration: Path, tmp_path: Path) -> None:
    meta = load_calibration(str(calibration)).meta
    recording = with_sidecar(recordings[0], tmp_path, thermal_radiometry="decikelvin")
    converted = convert_recording(str(recording), meta, radiometry=RELATIVE)
    assert converted.meta.thermal_radiometry == RELATIVE


def test_a_bad_profile_in_trial_yaml_names_file_and_field(recordings: list[Path], calibration: Path,
                                                          tmp_path: Path) -> None:
    meta = load_calibration(str(calibration)).meta
    recording = with_sidecar(recordings[0], tmp_path, thermal_radiometry="linear:0,0")
    with pytest.raises(RadiometryError) as err:
        convert_recording(str(recording), meta)
    assert "trial.yaml thermal_radiometry" in str(err.value) and "scale_k_per_count" in str(err.value)
    assert str(recording) in str(err.value)


@pytest.mark.parametrize("suffix", [".zarr", ".h5"])
def test_cli_option_overrides_trial_yaml_and_is_written(recordings: list[Path], calibration: Path,
                                                        tmp_path: Path, suffix: str) -> None:
    recording = with_sidecar(recordings[0], tmp_path, thermal_radiometry="decikelvin")
    out = tmp_path / f"ds{suffix}"
    result = CliRunner().invoke(cli, ["ingest", str(recording), "--calibration", str(calibration), "-o", str(out),
                                      "--thermal-radiometry", "relative"])
    assert result.exit_code == 0, result.output
    with uwlpd.open_dataset(out) as ds:
        trial = ds.trials[recording.name]
        assert trial.meta.thermal_radiometry == trial.thermal_radiometry == RELATIVE
        assert trial.thermal.attrs["units"] == "1" and "scale_factor" not in trial.thermal.attrs
        assert trial.meta.provenance is not None
        assert trial.meta.provenance.groundtruth["thermal_radiometry"] == "relative"
    assert validate_dataset(str(out)).ok
    png = tmp_path / "shown.png"
    shown = CliRunner().invoke(cli, ["show", str(out), recording.name, "--frame", "-1", "-o", str(png)])
    assert shown.exit_code == 0, shown.output  # relative counts are shown as counts
    assert cv2.imread(str(png)) is not None


def test_cli_refuses_a_bad_option_without_traceback(recordings: list[Path], calibration: Path,
                                                    tmp_path: Path) -> None:
    result = CliRunner().invoke(cli, ["ingest", str(recordings[0]), "--calibration", str(calibration),
                                      "-o", str(tmp_path / "ds.zarr"), "--thermal-radiometry", "linear:-0.01,0"])
    assert result.exit_code == 1
    assert "--thermal-radiometry" in result.output and "scale_k_per_count" in result.output
    assert "Traceback" not in result.output and not (tmp_path / "ds.zarr").exists()


# -- 8-bit thermal -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def eight_bit(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A folder capture whose thermal frames are 8-bit (each stretched to 0-255), and its calibration."""
    out = tmp_path_factory.mktemp("eight")
    params = random_trial_params(0, 9, frames=FRAMES, scale=SCALE)
    params = params.model_copy(update={"trial_id": "eight-bit", "variables": params.variables.model_copy(
        update={"fill": 90, "trajectory": "dump", "motion": "minimal"})})
    recording = write_robot_trial(out, params, fmt="folder")
    for frame in sorted((recording / "thermal").iterdir()):
        counts = cv2.imread(str(frame), cv2.IMREAD_UNCHANGED)
        assert counts.dtype == np.uint16
        display = cv2.normalize(counts, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
        assert cv2.imwrite(str(frame), display)
    return recording, truth_calibration(recording, out / "calib.json")


def test_8bit_thermal_is_refused_without_the_relative_profile(eight_bit: tuple[Path, Path]) -> None:
    recording, calibration = eight_bit
    meta = load_calibration(str(calibration)).meta
    with pytest.raises(ThermalBitDepthError) as err:
        convert_recording(str(recording), meta)
    text = str(err.value)
    assert str(recording) in text and "trial 'eight-bit'" in text and "8-bit" in text
    assert "--thermal-radiometry relative" in text and "linear 0.01 K/count" in text


def test_8bit_thermal_with_the_relative_profile(eight_bit: tuple[Path, Path]) -> None:
    recording, calibration = eight_bit
    meta = load_calibration(str(calibration)).meta
    converted = convert_recording(str(recording), meta, radiometry=RELATIVE)
    assert converted.meta.thermal_radiometry == RELATIVE
    assert np.asarray(converted.arrays["thermal"]).max() <= 255


def test_8bit_refusal_through_the_cli(eight_bit: tuple[Path, Path], tmp_path: Path) -> None:
    recording, calibration = eight_bit
    result = CliRunner().invoke(cli, ["ingest", str(recording), "--calibration", str(calibration),
                                      "-o", str(tmp_path / "ds.zarr")])
    assert result.exit_code == 1
    assert "ThermalBitDepthError" in result.output and "--thermal-radiometry relative" in result.output
    assert str(recording) in result.output and "Traceback" not in result.output


# -- real raw 16-bit counts of unknown radiometry ------------------------------------------


def optris_capture(tmp_path: Path) -> tuple[Path, list[np.ndarray]]:
    """A folder capture in ``tmp_path`` holding only a thermal stream: the real Optris frames."""
    if not OPTRIS.is_dir():
        pytest.skip(f"real outside data not found at {OPTRIS}")
    capture = tmp_path / "optris"
    (capture / "thermal").mkdir(parents=True)
    rows, frames = ["stream,index,stamp_ns,path"], []
    for index, source in enumerate(sorted(OPTRIS.glob("frame*.png"))):
        shutil.copy(source, capture / "thermal" / source.name)
        rows.append(f"thermal,{index},{1_700_000_000_000_000_000 + index * 33_000_000},thermal/{source.name}")
        frames.append(cv2.imread(str(source), cv2.IMREAD_UNCHANGED))
    (capture / "timestamps.csv").write_text("\n".join(rows) + "\n")
    return capture, frames


def test_real_raw16_thermal_read_as_relative_counts(tmp_path: Path) -> None:
    capture, pngs = optris_capture(tmp_path)
    assert len(pngs) == 10 and all(p.dtype == np.uint16 and p.shape == (288, 382) for p in pngs)
    recording = open_recording(str(capture))
    stream = recording.thermal
    assert stream.source_dtype == "uint16" and stream.frames.dtype == np.uint16
    np.testing.assert_array_equal(stream.frames, np.stack(pngs))
    assert int(stream.frames.min()) > 2400 and int(stream.frames.max()) < 3800
    check_bit_depth(recording, "optris", RELATIVE)  # 16-bit: any profile may read it; relative fits
    assert layout.thermal_attrs(RELATIVE)["units"] == "1"
    # the counts stored under the relative profile come back unchanged, with no temperature
    meta = robot_meta("optris", np.random.default_rng(0)).model_copy(update={"thermal_radiometry": RELATIVE})
    arrays = {**robot_arrays(10, 12, 16), "thermal": stream.frames}
    with uwlpd.create_dataset(tmp_path / "ds.zarr", uwlpd.DatasetInfo(name="optris")) as w:
        w.add_trial(meta, arrays)
    with uwlpd.open_dataset(tmp_path / "ds.zarr") as ds:
        trial = ds.trials["optris"]
        np.testing.assert_array_equal(trial.thermal[:], np.stack(pngs))
        assert trial.thermal_radiometry == RELATIVE
        with pytest.raises(uwlpd.errors.NoTemperatureError):
            trial.thermal_c(0)
