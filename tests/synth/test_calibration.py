"""Calibration boards are found by OpenCV in both cameras, and the truth says where."""

from __future__ import annotations

import csv
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from uwlpd.errors import SynthError
from uwlpd.meta import BoardSpec
from uwlpd.synth import BoardRecordingParams, load_truth, write_calibration_recording

FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01)


@pytest.fixture(scope="module")
def calib_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    params = BoardRecordingParams(poses=3, frames_per_pose=1, gap_frames=1, seed=2)
    return write_calibration_recording(tmp_path_factory.mktemp("calib"), params, "folder")


def _frames(root: Path, stream: str) -> list[np.ndarray]:
    with open(root / "timestamps.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["stream"] == stream]
    return [cv2.imread(str(root / r["path"]), cv2.IMREAD_UNCHANGED) for r in rows]


def _inverted(counts: np.ndarray) -> np.ndarray:
    return 255 - cv2.normalize(counts.astype(np.float32), None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)


def test_board_found_in_both_cameras_exactly_where_the_truth_says(calib_dir: Path) -> None:
    truth = load_truth(calib_dir)
    visible = truth.extra["board_visible"]
    assert visible.tolist() == [False, True] * 3
    colors, thermals = _frames(calib_dir, "color"), _frames(calib_dir, "thermal")
    for i, (rgb, counts) in enumerate(zip(colors, thermals, strict=True)):
        gray_c, gray_t = cv2.cvtColor(rgb, cv2.COLOR_BGR2GRAY), _inverted(counts)
        ok_c, corners_c = cv2.findChessboardCorners(gray_c, (9, 6), flags=FLAGS)
        ok_t, corners_t = cv2.findChessboardCorners(gray_t, (9, 6), flags=FLAGS)
        assert ok_c == ok_t == bool(visible[i])
        if ok_c:
            corners_c = cv2.cornerSubPix(gray_c, corners_c, (9, 9), (-1, -1), SUBPIX)
            corners_t = cv2.cornerSubPix(gray_t, corners_t, (9, 9), (-1, -1), SUBPIX)
            for found, true in (
                (corners_c, truth.extra["corners_color"][i]),
                (corners_t, truth.extra["corners_thermal"][i]),
            ):
                found = found.reshape(-1, 2)
                if np.linalg.norm(found[0] - true[0]) > np.linalg.norm(found[0] - true[-1]):
                    found = found[::-1]
                assert np.abs(found - true).max() < 0.6


def test_true_affine_maps_true_corners(calib_dir: Path) -> None:
    # exact at each board's depth once the parallax is added; the boards' small tilts remain
    truth = load_truth(calib_dir)
    vis = truth.extra["board_visible"]
    depths = truth.extra["board_depth_m"][vis]
    assert depths.max() - depths.min() > 0.1  # the poses step through depth
    assert truth.parallax_px_m is not None
    for pt, pc, z in zip(truth.extra["corners_thermal"][vis], truth.extra["corners_color"][vis], depths, strict=True):
        affine = truth.affine_thermal_to_color.copy()
        affine[:, 2] += truth.parallax_px_m * (1 / z - 1 / truth.affine_depth_m)
        mapped = np.concatenate([pt, np.ones((len(pt), 1))], 1) @ affine.T
        assert np.sqrt(((mapped - pc) ** 2).sum(1).mean()) < 0.5


def test_sidecar_and_board_size(tmp_path: Path, calib_dir: Path) -> None:
    side = yaml.safe_load((calib_dir / "calibration.yaml").read_text())
    assert side["board"] == {"cols": 9, "rows": 6} and side["kind"] == "calibration"
    params = BoardRecordingParams(poses=1, frames_per_pose=1, gap_frames=0, board=BoardSpec(cols=7, rows=5))
    rec = write_calibration_recording(tmp_path, params, "folder")
    gray = cv2.cvtColor(_frames(rec, "color")[0], cv2.COLOR_BGR2GRAY)
    assert cv2.findChessboardCorners(gray, (7, 5), flags=FLAGS)[0]


def test_board_that_cannot_fit_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(SynthError, match="board poses"):
        write_calibration_recording(tmp_path, BoardRecordingParams(square_m=0.2, poses=2, scale=0.25), "folder")
