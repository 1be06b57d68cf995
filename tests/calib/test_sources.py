"""Where board views come from: recordings with any streams, folders in real layouts, small and
16-bit images; and the messages when they cannot be used."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from uwlpd.calib.calibrate import CalibrationParams, calibrate_path
from uwlpd.calib.sources import board_frames
from uwlpd.cli.main import cli
from uwlpd.errors import CalibrationError, RecordingError
from uwlpd.synth.calibration import BoardRecordingParams, write_calibration_recording

SMALL = dict(poses=4, frames_per_pose=1, gap_frames=1, scale=0.5)


@pytest.fixture(scope="module")
def boards(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The same boards (same seed) recorded with and without a depth stream, and as ROS 1-encoded MCAP."""
    out = tmp_path_factory.mktemp("boards")
    return {
        "depth": write_calibration_recording(out, BoardRecordingParams(recording_id="with-depth", **SMALL)),  # type: ignore[arg-type]
        "no-depth": write_calibration_recording(
            out, BoardRecordingParams(recording_id="no-depth", depth=False, **SMALL)),  # type: ignore[arg-type]
        "ros1": write_calibration_recording(
            out, BoardRecordingParams(recording_id="ros1", **SMALL), "mcap-ros1"),  # type: ignore[arg-type]
    }


def probe_points(size: list[int]) -> np.ndarray:
    w, h = size
    return np.stack(np.meshgrid(np.linspace(0, w, 7), np.linspace(0, h, 7)), -1).reshape(-1, 2)


def test_board_recording_without_depth(boards: dict[str, Path]) -> None:
    """Color + thermal alone give the paper's affine, the same as the boards with depth and no parallax."""
    alone = calibrate_path(str(boards["no-depth"]))
    flat = calibrate_path(str(boards["depth"]), CalibrationParams(parallax=False))
    with_parallax = calibrate_path(str(boards["depth"]))
    assert alone.meta.parallax_px_m is None and with_parallax.meta.parallax_px_m is not None
    assert alone.report is not None and len(alone.report.found_both) == 4
    probe = probe_points(alone.meta.thermal_size)
    difference = alone.map.to_color(probe) - flat.map.to_color(probe)
    assert float(np.abs(difference).max()) <= 0.05


def test_ros1_encoded_board_recording(boards: dict[str, Path]) -> None:
    ros1 = calibrate_path(str(boards["ros1"]))
    cdr = calibrate_path(str(boards["depth"]))
    np.testing.assert_allclose(ros1.map.affine, cdr.map.affine, atol=1e-9)


def test_topics_are_chosen_on_the_command_line(boards: dict[str, Path], tmp_path: Path) -> None:
    run = CliRunner().invoke(cli, ["calibrate", str(boards["depth"]), "-o", str(tmp_path / "a" / "b" / "c.json"),
                                   "--thermal-topic", "/thermal/image_raw", "--depth-topic", "/nowhere"])
    assert run.exit_code == 1 and "Traceback" not in run.output
    assert "--depth-topic '/nowhere' is not an image topic" in run.stderr
    run = CliRunner().invoke(cli, ["calibrate", str(boards["no-depth"]), "-o", str(tmp_path / "a" / "b" / "c.json"),
                                   "--color-topic", "/camera/color/image_raw", "--thermal-topic", "/thermal/image_raw"])
    assert run.exit_code == 0, run.output
    assert (tmp_path / "a" / "b" / "c.json").is_file() and (tmp_path / "a" / "b" / "c.detections.png").is_file()
    assert "no parallax" in run.stdout


def test_a_recording_without_thermal_says_what_it_has(boards: dict[str, Path], tmp_path: Path) -> None:
    from mcap.reader import make_reader
    from mcap.writer import Writer

    source = next(boards["no-depth"].glob("*.mcap"))
    color_only = tmp_path / "color-only.mcap"
    with open(source, "rb") as src, open(color_only, "wb") as dst:
        reader, writer = make_reader(src), Writer(dst)
        writer.start()
        ids: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages():
            if channel.topic.startswith("/thermal"):
                continue
            if channel.id not in ids:
                schema_id = writer.register_schema(schema.name, schema.encoding, schema.data)
                ids[channel.id] = writer.register_channel(channel.topic, channel.message_encoding, schema_id)
            writer.add_message(ids[channel.id], message.log_time, message.data, message.publish_time)
        writer.finish()
    with pytest.raises(RecordingError, match=r"no thermal stream; streams present: color"):
        calibrate_path(str(color_only))


@pytest.mark.parametrize("scale", [0.25, 0.2])
def test_small_images_calibrate(tmp_path: Path, scale: float) -> None:
    """160x120 color and thermal (and smaller): the detector searches an enlarged copy."""
    board = write_calibration_recording(tmp_path, BoardRecordingParams(poses=5, frames_per_pose=1, gap_frames=1,
                                                                       scale=scale))
    result = calibrate_path(str(board))
    assert result.report is not None and len(result.report.found_both) == 5
    assert result.meta.color_size[0] == round(640 * scale)
    assert result.meta.rmse_thermal_px is not None and result.meta.rmse_thermal_px < 1.0


def test_subfolders_of_any_bit_depth(boards: dict[str, Path], tmp_path: Path) -> None:
    """visible/ + thermal/ paired by file name; 16-bit color PNGs and 8-bit thermal JPEGs."""
    folder = tmp_path / "pairs"
    (folder / "visible").mkdir(parents=True)
    (folder / "thermal").mkdir()
    frames = [f for f in board_frames(str(boards["depth"])) if f.name.endswith(("1", "3", "5", "7"))]
    for frame in frames:
        gray = cv2.cvtColor(frame.color, cv2.COLOR_RGB2GRAY).astype(np.uint16) * 257
        cv2.imwrite(str(folder / "visible" / f"{frame.name}.png"), gray)
        counts = frame.thermal.astype(np.float32)
        u8 = np.clip((counts - counts.min()) / (np.ptp(counts) + 1e-6) * 255, 0, 255).astype(np.uint8)
        cv2.imwrite(str(folder / "thermal" / f"{frame.name}.jpg"), u8, [cv2.IMWRITE_JPEG_QUALITY, 95])
    cv2.imwrite(str(folder / "visible" / "extra.png"), np.zeros((4, 4), np.uint8))  # no partner: ignored
    views = list(board_frames(str(folder)))
    assert [v.name for v in views] == [f.name for f in frames]
    assert views[0].color.dtype == np.uint16 and views[0].thermal.dtype == np.uint8
    result = calibrate_path(str(folder), CalibrationParams(min_frames=len(frames)))
    reference = calibrate_path(str(boards["depth"]), CalibrationParams(parallax=False))
    probe = probe_points(result.meta.thermal_size)
    assert float(np.abs(result.map.to_color(probe) - reference.map.to_color(probe)).max()) < 1.5


def test_a_folder_with_unexpected_names(tmp_path: Path) -> None:
    folder = tmp_path / "shots"
    (folder / "rgb_images").mkdir(parents=True)
    (folder / "ir").mkdir()
    cv2.imwrite(str(folder / "rgb_images" / "a.png"), np.zeros((8, 8), np.uint8))
    cv2.imwrite(str(folder / "ir" / "a.png"), np.zeros((8, 8), np.uint8))
    with pytest.raises(CalibrationError) as caught:
        calibrate_path(str(folder))
    message = str(caught.value)
    assert "expected subfolders visible/ or color/ or rgb/ and thermal/ or ir/ or lwir/" in message
    assert "found: ir, rgb_images" in message
    run = CliRunner().invoke(cli, ["calibrate", str(folder), "-o", str(tmp_path / "c.json")])
    assert run.exit_code == 1 and "Traceback" not in run.output and "no image pairs" in run.stderr
    (folder / "color").mkdir()
    cv2.imwrite(str(folder / "color" / "b.png"), np.zeros((8, 8), np.uint8))
    with pytest.raises(CalibrationError, match=r"color/ has 1 images and ir/ 1, but no file name stem is in both"):
        calibrate_path(str(folder))


def test_an_unreadable_image_names_the_file(tmp_path: Path) -> None:
    for sub in ("visible", "thermal"):
        (tmp_path / sub).mkdir()
        (tmp_path / sub / "01.png").write_bytes(b"not a png")
    with pytest.raises(CalibrationError, match=r"visible/01\.png: not a readable image"):
        calibrate_path(str(tmp_path))
