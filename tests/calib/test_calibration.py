"""Calibration: the SVD affine, corner correspondence, synthetic boards with known truth, real photos."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from uwlpd.calib.calibrate import (
    CalibrationParams,
    calibrate,
    calibrate_path,
    load_calibration,
    save_calibration,
)
from uwlpd.calib.detect import orient_like
from uwlpd.calib.fit import apply_affine, fit_affine, fit_frames, rmse
from uwlpd.calib.sources import BoardFrame, board_frames, frames_from_folder
from uwlpd.cli.main import cli
from uwlpd.errors import CalibrationError
from uwlpd.meta.calibration import BoardSpec
from uwlpd.progress import ProgressEvent
from uwlpd.synth.calibration import BoardRecordingParams as BoardRecording
from uwlpd.synth.calibration import write_calibration_recording
from uwlpd.synth.truth import Truth, load_truth

from ..progress_checks import completed_task

AFFINE = np.array([[0.9, -0.05, 12.0], [0.04, 0.95, -7.5]])


def grid(cols: int = 9, rows: int = 6, step: float = 20.0, origin: tuple[float, float] = (50.0, 40.0)) -> np.ndarray:
    ys, xs = np.mgrid[0:rows, 0:cols]
    return np.stack([origin[0] + xs * step, origin[1] + ys * step], -1).reshape(-1, 2).astype(float)


def test_fit_affine_exact() -> None:
    pt = grid()
    fitted = fit_affine(pt, apply_affine(AFFINE, pt))
    np.testing.assert_allclose(fitted, AFFINE, atol=1e-9)
    assert rmse(fitted, pt, apply_affine(AFFINE, pt)) < 1e-9


def test_fit_affine_rejects_collinear_points() -> None:
    line = np.stack([np.arange(10.0), 2 * np.arange(10.0)], -1)
    with pytest.raises(CalibrationError, match="collinear"):
        fit_affine(line, line)


def test_outlier_frame_is_rejected() -> None:
    rng = np.random.default_rng(0)
    frames = {}
    for i in range(6):
        pt = grid(origin=(30.0 + 10 * i, 20.0 + 5 * i))
        pc = apply_affine(AFFINE, pt) + rng.normal(0, 0.1, pt.shape)
        frames[f"f{i}"] = (pt, pc)
    pt, pc = frames["f3"]
    frames["f3"] = (pt, pc + np.array([6.0, -4.0]))  # a frame whose thermal image lags
    fit = fit_frames(frames)
    assert fit.rejected == ["f3"] and "f3" not in fit.used
    assert fit.rmse_px < 0.2 and fit.frame_rmse_px["f3"] > 5
    # in thermal px the same errors are divided by the map's scale (~0.92 color px per thermal px)
    scale = np.sqrt(abs(np.linalg.det(AFFINE[:, :2])))
    assert fit.frame_rmse_thermal_px["f3"] == pytest.approx(fit.frame_rmse_px["f3"] / scale, rel=0.02)
    probe = grid(origin=(0.0, 0.0), step=40.0)
    np.testing.assert_allclose(apply_affine(fit.affine, probe), apply_affine(AFFINE, probe), atol=0.1)


@pytest.mark.parametrize(("flip_rows", "flip_cols"), [(False, False), (True, False), (False, True), (True, True)])
def test_corner_order_made_to_correspond(flip_rows: bool, flip_cols: bool) -> None:
    board = BoardSpec(cols=9, rows=6)
    color = grid()
    thermal = apply_affine(np.array([[1.1, 0.02, -5.0], [-0.01, 1.08, 3.0]]), color).reshape(6, 9, 2)
    scrambled = thermal[::-1] if flip_rows else thermal
    scrambled = scrambled[:, ::-1] if flip_cols else scrambled
    np.testing.assert_allclose(orient_like(scrambled.reshape(-1, 2), color, board), thermal.reshape(-1, 2))


@pytest.fixture(scope="module")
def board_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("board")
    return write_calibration_recording(out, BoardRecording(poses=5, frames_per_pose=2, gap_frames=1, scale=0.5))


def true_affine_at(truth: Truth, depth_m: float) -> np.ndarray:
    assert truth.parallax_px_m is not None
    out = truth.affine_thermal_to_color.copy()
    out[:, 2] += truth.parallax_px_m * (1 / depth_m - 1 / truth.affine_depth_m)
    return out


def test_synthetic_board_recovers_true_affine(board_recording: Path) -> None:
    result = calibrate_path(str(board_recording))
    truth = load_truth(board_recording / "truth.npz")
    assert result.meta.rmse_px <= 0.5
    assert result.report is not None and len(result.report.missing) >= 3  # gap frames, board out of view
    fitted = result.map
    assert fitted.parallax is not None and fitted.reference_depth_m is not None
    # the boards stand 0.54-0.69 m away: the parallax is measured, within 5 % of the true one
    assert np.linalg.norm(fitted.parallax - truth.parallax_px_m) < 0.05 * np.linalg.norm(truth.parallax_px_m)
    # at the detected corners (the board's depth) the fitted map is the true one within 0.5 px RMS
    reference = fitted.reference_depth_m
    assert result.points_thermal is not None
    true_points = apply_affine(true_affine_at(truth, reference), result.points_thermal)
    assert rmse(fitted.affine, result.points_thermal, true_points) <= 0.5
    # and so it is over the whole thermal image (a 9x9 grid of points, extrapolating past the
    # board), at the reference depth and at the table's depth and nearer, where no board stood
    w, h = result.meta.thermal_size
    probe = np.stack(np.meshgrid(np.linspace(0, w, 9), np.linspace(0, h, 9)), -1).reshape(-1, 2)
    for depth in (reference, truth.affine_depth_m, 0.45, 0.9):
        assert rmse(fitted.affine_at(depth), probe, apply_affine(true_affine_at(truth, depth), probe)) <= 0.5


def test_fit_parallax_exact() -> None:
    """Boards at three depths, corners mapped by an affine plus parallax: both come back exactly."""
    parallax, reference = np.array([2.9, -11.5]), 0.6
    frames, inverse_depth = {}, {}
    for i, depth in enumerate((0.5, 0.6, 0.75)):
        pt = grid(origin=(40.0 + 15 * i, 30.0 + 10 * i))
        frames[f"f{i}"] = (pt, apply_affine(AFFINE, pt) + parallax * (1 / depth - 1 / reference))
        inverse_depth[f"f{i}"] = np.full(len(pt), 1 / depth)
    fit = fit_frames(frames, inverse_depth=inverse_depth)
    assert fit.map.parallax is not None and fit.map.reference_depth_m == pytest.approx(reference)
    np.testing.assert_allclose(fit.map.parallax, parallax, atol=1e-9)
    np.testing.assert_allclose(fit.affine, AFFINE, atol=1e-9)
    assert fit.rmse_px < 1e-9 and fit.rejected == []
    # the plain affine cannot follow: it is off by the parallax between the depths
    assert fit_frames(frames).rmse_px > 0.5


def test_folder_of_pairs_with_depth_images(board_recording: Path, tmp_path: Path) -> None:
    """color<key> + thermal<key> + depth<key>.png: the parallax is fitted as from the recording."""
    frames = [f for f in board_frames(str(board_recording)) if f.depth is not None]
    for i, frame in enumerate(frames):
        cv2.imwrite(str(tmp_path / f"color{i:02d}.png"), cv2.cvtColor(frame.color, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(tmp_path / f"thermal{i:02d}.png"), frame.thermal)
        cv2.imwrite(str(tmp_path / f"depth{i:02d}.png"), frame.depth)
    from_folder = calibrate_path(str(tmp_path)).meta
    from_recording = calibrate_path(str(board_recording)).meta
    assert from_folder.parallax_px_m is not None and from_recording.parallax_px_m is not None
    np.testing.assert_allclose(from_folder.parallax_px_m, from_recording.parallax_px_m, atol=1e-6)
    cv2.imwrite(str(tmp_path / "depth00.png"), np.zeros((4, 4), np.uint16))
    with pytest.raises(CalibrationError, match=r"depth00\.png: a depth image must be a uint16"):
        calibrate_path(str(tmp_path))


def test_boards_at_one_depth_fit_no_parallax(board_recording: Path) -> None:
    frames = list(board_frames(str(board_recording)))
    flat = [BoardFrame(f.name, f.color, f.thermal, None) for f in frames]  # no depth
    assert calibrate(flat).meta.parallax_px_m is None
    assert calibrate(frames, CalibrationParams(min_depth_span_m=0.5)).meta.parallax_px_m is None
    assert calibrate(frames, CalibrationParams(parallax=False)).meta.reference_depth_m is None
    assert calibrate(frames).meta.parallax_px_m is not None


def test_save_and_load(board_recording: Path, tmp_path: Path) -> None:
    result = calibrate_path(str(board_recording))
    written = save_calibration(result, str(tmp_path / "calib.json"))
    assert [Path(p).name for p in written] == ["calib.json", "calib.points.npz"]
    loaded = load_calibration(written[0])
    assert loaded.meta == result.meta and loaded.points_color is not None and loaded.points_thermal is not None
    np.testing.assert_array_equal(loaded.points_color, result.points_color)
    np.testing.assert_array_equal(loaded.map.affine, result.map.affine)
    assert json.loads(Path(written[0]).read_text())["calibration_id"] == result.meta.calibration_id


def test_too_few_boards_names_the_frames() -> None:
    blank = np.full((120, 160), 128, np.uint8)
    frames = [BoardFrame(f"frame_{i:04d}", blank, blank.astype(np.uint16)) for i in range(4)]
    with pytest.raises(CalibrationError, match=r"found in color in 0 of 4 views and thermal in 0 of 4 views; "
                       r"in both cameras in 0 of 4 views \(none\); at least 3"):
        calibrate(frames, CalibrationParams(), source="empty.mcap")


def test_fit_worse_than_limit_is_an_error(board_recording: Path) -> None:
    with pytest.raises(CalibrationError, match=r"above the limit of 0\.01 thermal px"):
        calibrate_path(str(board_recording), CalibrationParams(max_rmse_px=0.01))


def test_real_stereo_photos(shared_data: Path) -> None:
    """Left plays color and right thermal: the corners correspond; one map cannot fit every view.

    A single affine is exact at one depth only. The board moves in depth between these views:
    the mean left-right disparity of a view ranges over ~115-175 px, so the views disagree by
    tens of px and the calibration refuses, naming the two views furthest apart. With a limit
    that admits the spread the fit is written; a wrong correspondence (grid reversed) would put
    corners a board width apart (~300 px), an RMSE above 100 px.
    """
    folder = shared_data / "opencv-stereo-chessboard"
    with pytest.raises(CalibrationError, match=r"The views disagree: .* put the board \d+\.\d thermal px apart"):
        calibrate_path(str(folder))
    result = calibrate_path(str(folder), CalibrationParams(max_rmse_px=30.0))
    assert result.report is not None and len(result.report.found_both) == 13
    assert result.meta.rmse_thermal_px is not None and result.meta.rmse_thermal_px < 30.0
    for view in result.meta.frames_used:
        pt, pc = result.view_points(view)
        own = fit_affine(pt, pc)
        assert rmse(own, pt, pc) < 8.0  # each view alone: a near-exact affine, so the order corresponds
        assert np.linalg.det(own[:, :2]) > 0.8  # no flip between the cameras
        disparity = pc[:, 0] - pt[:, 0]
        assert (disparity > 80).all()  # every corner is right of its partner, as a stereo pair sees it
    names = [f.name for f in frames_from_folder(str(folder))]
    assert names == ["01", "02", "03", "04", "05", "06", "07", "08", "09", "11", "12", "13", "14"]


def test_cli_calibrate(board_recording: Path, tmp_path: Path) -> None:
    out = tmp_path / "calib.json"
    result = CliRunner().invoke(cli, ["calibrate", str(board_recording), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert "RMSE" in result.stdout and (tmp_path / "calib.overlay.png").stat().st_size > 1000
    assert "parallax (" in result.stdout and "px m" in result.stdout
    flat = CliRunner().invoke(cli, ["calibrate", str(board_recording), "-o", str(out), "--no-parallax"])
    assert flat.exit_code == 0 and "no parallax" in flat.stdout
    assert json.loads(out.read_text())["parallax_px_m"] is None
    bad = CliRunner().invoke(cli, ["calibrate", str(board_recording), "-o", str(out), "--board", "7x7"])
    assert bad.exit_code == 1 and "7x7 board was found in color in 0 of" in bad.stderr


def test_a_format_1_1_calibration_still_loads(tmp_path: Path) -> None:
    """Written before lenses and mappings: no mapping, lenses or thermal-px fields."""
    old = {"calibration_id": "old", "affine": AFFINE.tolist(), "rmse_px": 0.3, "frame_rmse_px": {"f0": 0.3},
           "frames_used": ["f0"], "color_size": [640, 480], "thermal_size": [640, 512],
           "parallax_px_m": [2.0, -8.0], "reference_depth_m": 0.6}
    path = tmp_path / "old.json"
    path.write_text(json.dumps(old))
    loaded = load_calibration(str(path))
    assert loaded.meta.mapping == "affine" and loaded.meta.thermal_lens is None and loaded.points_color is None
    assert loaded.map.is_affine and loaded.map.parallax is not None
    probe = grid()
    np.testing.assert_allclose(loaded.map.to_color(probe, np.full(len(probe), 1 / 0.6)), apply_affine(AFFINE, probe))


@pytest.mark.parametrize("turns", range(4))
def test_square_board_order_made_to_correspond(turns: int) -> None:
    """A square board may come out transposed as well as reversed: all eight orders come back."""
    board = BoardSpec(cols=5, rows=5)
    color = grid(5, 5)
    thermal = apply_affine(np.array([[0.9, 0.03, 4.0], [-0.02, 0.95, -2.0]]), color).reshape(5, 5, 2)
    for transposed in (False, True):
        scrambled = np.rot90(thermal, turns, axes=(0, 1))
        scrambled = scrambled.transpose(1, 0, 2) if transposed else scrambled
        np.testing.assert_allclose(orient_like(scrambled.reshape(-1, 2), color, board), thermal.reshape(-1, 2))


def test_views_of_different_sizes_are_refused(board_recording: Path) -> None:
    frames = list(board_frames(str(board_recording)))[:4]
    small = frames[2]
    frames[2] = BoardFrame(small.name, small.color[:-8], small.thermal, None)
    with pytest.raises(CalibrationError, match=rf"view {small.name} is color \d+x\d+, thermal .* but the first view"):
        calibrate(frames)


def test_damaged_calibration_files_are_typed_errors(board_recording: Path, tmp_path: Path) -> None:
    path = tmp_path / "calib.json"
    save_calibration(calibrate_path(str(board_recording)), str(path))
    points = tmp_path / "calib.points.npz"
    np.savez(points, points_color=np.zeros((3, 2), np.float32), points_thermal=np.zeros((3, 2), np.float32))
    with pytest.raises(CalibrationError, match=r"calib\.points\.npz: corners \(3, 2\) / \(3, 2\) do not belong"):
        load_calibration(str(path))
    points.write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(CalibrationError, match="not a readable corner file"):
        load_calibration(str(path))
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(CalibrationError, match="cannot read calibration JSON"):
        load_calibration(str(path))


def test_cli_refuses_bad_option_values(board_recording: Path, tmp_path: Path) -> None:
    for option in (["--max-rmse", "0"], ["--min-frames", "0"], ["--every", "0"]):
        run = CliRunner().invoke(cli, ["calibrate", str(board_recording), "-o", str(tmp_path / "c.json"), *option])
        assert run.exit_code == 2 and "Traceback" not in run.output and "Invalid value" in run.output


def test_progress_counts_every_view(board_recording: Path) -> None:
    """One "calibrate" event per view read, its total learnt at the end (a recording's length is not known up front)."""
    views = [frame.name for frame in board_frames(str(board_recording))]
    events: list[ProgressEvent] = []
    result = calibrate_path(str(board_recording), progress=events.append)
    mine = completed_task(events, "calibrate", len(views), "view")
    assert [e.item for e in mine[1:-1]] == views and all(e.total is None for e in mine[:-1])
    assert result.report is not None and result.report.views == views
