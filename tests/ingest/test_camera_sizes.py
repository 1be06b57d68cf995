"""Camera sizes in trial.yaml (or CameraInfo) are checked against the images at ingest."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from uwlpd.calib.calibrate import load_calibration
from uwlpd.cli.main import cli
from uwlpd.errors import MetadataError
from uwlpd.ingest.trial import convert_recording


def _with_camera(recording: Path, tmp_path: Path, role: str, **sizes: int) -> Path:
    """A copy of ``recording`` whose trial.yaml gives ``role``'s camera these sizes."""
    copy = tmp_path / recording.name
    shutil.copytree(recording, copy)
    meta = yaml.safe_load((copy / "trial.yaml").read_text())
    meta[f"{role}_camera"].update(sizes)
    (copy / "trial.yaml").write_text(yaml.safe_dump(meta))
    return copy


@pytest.mark.parametrize(("role", "sizes", "message"), [
    ("color", {"width": 10**20}, r"trial\.yaml color_camera is 100000000000000000000x120 but the color images are "
                                 r"160x120 \(width x height\); color_camera\.width must match the images"),
    ("color", {"width": 120, "height": 160}, r"color_camera is 120x160 but the color images are 160x120 .*"
                                             r"color_camera\.width and color_camera\.height must match"),
    ("thermal", {"height": 512}, r"trial\.yaml thermal_camera is 160x512 but the thermal images are 160x128 .*"
                                 r"thermal_camera\.height must match"),
])
def test_a_camera_size_that_is_not_the_images_is_an_error(recordings: list[Path], calibration: Path, tmp_path: Path,
                                                          role: str, sizes: dict[str, int], message: str) -> None:
    copy = _with_camera(recordings[0], tmp_path, role, **sizes)
    with pytest.raises(MetadataError, match=message):
        convert_recording(str(copy), load_calibration(str(calibration)).meta)


def test_the_cli_says_so_without_a_traceback(recordings: list[Path], calibration: Path, tmp_path: Path) -> None:
    copy = _with_camera(recordings[0], tmp_path, "color", width=10**20)
    result = CliRunner().invoke(cli, ["ingest", str(copy), "--calibration", str(calibration),
                                      "-o", str(tmp_path / "ds.zarr")])
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert "color_camera.width must match the images" in result.stderr
