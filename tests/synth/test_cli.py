"""``uwlpd synth`` commands: they write what they say, and bad arguments give a clean error."""

from __future__ import annotations

from pathlib import Path

import cv2
import pytest
from click.testing import CliRunner

from uwlpd.cli.main import cli


def _run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(cli, ["synth", *args])
    return result.exit_code, result.output


def test_robot_trials_in_every_format(tmp_path: Path) -> None:
    for fmt, suffix in (("mcap", ".mcap"), ("mcap-ros1", ".mcap"), ("ros1", ".bag")):
        code, out = _run(
            "robot", str(tmp_path / fmt), "--trials", "2", "--format", fmt, "--frames", "3", "--scale", "0.2"
        )
        assert code == 0, out
        dirs = sorted(p for p in (tmp_path / fmt).iterdir())
        assert [d.name for d in dirs] == ["synth-0000-0000", "synth-0000-0001"]
        assert (dirs[0] / f"{dirs[0].name}{suffix}").is_file() and (dirs[0] / "truth.npz").is_file()
    code, out = _run(
        "robot",
        str(tmp_path / "f"),
        "--format",
        "folder",
        "--frames",
        "3",
        "--scale",
        "0.2",
        "--no-phenomena",
    )
    assert code == 0, out
    assert (tmp_path / "f" / "synth-0000-0000" / "timestamps.csv").is_file()


@pytest.mark.parametrize(
    "args",
    [
        ("robot", "OUT", "--format", "avi"),
        ("robot", "OUT", "--trials", "0"),
        ("robot", "OUT", "--phenomena", "rain"),
        ("robot", "OUT", "--scale", "5"),
        ("calibration", "OUT", "--board", "nine"),
        ("sim", "OUT", "--size", "big"),
    ],
)
def test_bad_arguments_exit_non_zero_without_traceback(tmp_path: Path, args: tuple[str, ...]) -> None:
    code, out = _run(*[str(tmp_path / "x") if a == "OUT" else a for a in args])
    assert code != 0
    assert "Traceback" not in out


def test_existing_output_is_a_clean_error(tmp_path: Path) -> None:
    args = ("robot", str(tmp_path), "--frames", "2", "--scale", "0.1")
    assert _run(*args)[0] == 0
    code, out = _run(*args)
    assert code == 1 and out.startswith("error:") and "--overwrite" in out
    assert _run(*args, "--overwrite")[0] == 0


def test_calibration_sim_and_preview(tmp_path: Path) -> None:
    code, out = _run("calibration", str(tmp_path), "--poses", "2", "--scale", "0.3", "--format", "folder")
    assert code == 0, out
    assert (tmp_path / "synth-calib" / "calibration.yaml").is_file()
    code, out = _run("sim", str(tmp_path / "sim"), "--renders", "2", "--frames", "3", "--size", "40x30")
    assert code == 0, out
    assert len([p for p in (tmp_path / "sim").iterdir() if p.name.startswith("scene")]) == 2
    code, out = _run("preview", str(tmp_path / "p.png"), "--frames", "30")
    assert code == 0, out
    sheet = cv2.imread(str(tmp_path / "p.png"))
    assert sheet is not None and sheet.shape[1] == 4 * 320
