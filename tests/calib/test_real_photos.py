"""Calibration on real photos of a heated board: a UAV's visible (4056x3040) and thermal (640x480,
8-bit) cameras, six pairs in ``visible/`` and ``thermal/`` subfolders paired by file name."""

from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from uwlpd.calib.calibrate import CalibrationParams, calibrate_path, detect_view
from uwlpd.calib.sources import frames_from_folder
from uwlpd.cli.main import cli
from uwlpd.errors import CalibrationError
from uwlpd.meta.calibration import BoardSpec

BOARD = BoardSpec(cols=6, rows=5)
PAIRS = ["Img11", "Img12", "Img17", "Img21", "Img52", "Img56"]


@pytest.fixture
def uav(shared_data: Path) -> Path:
    return shared_data / "rgbt-checkerboard-uav"


def one_pair(uav: Path, root: Path, name: str) -> Path:
    """A folder holding one pair (links to the real files)."""
    folder = root / name
    for sub in ("visible", "thermal"):
        (folder / sub).mkdir(parents=True)
        os.symlink(uav / sub / f"{name}.jpg", folder / sub / f"{name}.jpg")
    return folder


def test_board_found_in_every_pair_in_both_cameras(uav: Path) -> None:
    frames = list(frames_from_folder(str(uav)))
    assert [f.name for f in frames] == PAIRS
    assert frames[0].color.shape == (3040, 4056) and frames[0].thermal.shape == (480, 640)
    for frame in frames:
        color, thermal = detect_view(frame, BOARD)
        assert color is not None and thermal is not None, frame.name
        assert color.shape == thermal.shape == (30, 2)
        # corresponding order: the first corner is the top-left one in both images
        for corners in (color, thermal):
            grid = corners.reshape(5, 6, 2)
            assert grid[0, -1, 0] > grid[0, 0, 0] and grid[-1, 0, 1] > grid[0, 0, 1]


@pytest.mark.parametrize("name", PAIRS)
def test_each_pair_alone_calibrates(uav: Path, tmp_path: Path, name: str) -> None:
    """One view: the affine within 2.5 thermal px, a homography within 1.2 (both reported)."""
    folder = one_pair(uav, tmp_path, name)
    result = calibrate_path(str(folder), CalibrationParams(board=BOARD, min_frames=1, max_rmse_px=2.5))
    models = result.meta.models
    assert models["affine"].rmse_thermal_px <= 2.5
    assert models["homography"].rmse_thermal_px <= 1.2
    assert models["homography"].rmse_thermal_px <= models["affine"].rmse_thermal_px + 1e-9
    # the color camera has ~4.8 color px per thermal px: residuals in color px are that much larger
    scale = float(np.sqrt(abs(np.linalg.det(result.affine[:, :2]))))
    assert 4.5 < scale < 5.1
    assert models["affine"].rmse_px == pytest.approx(scale * models["affine"].rmse_thermal_px, rel=0.1)
    homography = calibrate_path(str(folder), CalibrationParams(board=BOARD, min_frames=1, mapping="homography"))
    assert homography.meta.homography is not None
    assert homography.meta.rmse_thermal_px == pytest.approx(models["homography"].rmse_thermal_px)


def test_whole_folder_refuses_naming_the_disagreement(uav: Path, tmp_path: Path) -> None:
    """The six views put the board up to ~25 thermal px apart (no depth to model it): never a poor fit."""
    out = tmp_path / "out" / "calib.json"
    run = CliRunner().invoke(cli, ["calibrate", str(uav), "--board", "6x5", "-o", str(out)])
    assert run.exit_code == 1 and "Traceback" not in run.output
    assert "found in both cameras in 6 of 6 views" in run.stderr
    assert "The views disagree" in run.stderr and "thermal px apart" in run.stderr
    assert not out.exists() and not list(tmp_path.rglob("*.partial*"))
    with pytest.raises(CalibrationError, match="views disagree"):
        calibrate_path(str(uav), CalibrationParams(board=BOARD, mapping="homography"))


def test_whole_folder_within_a_loose_limit_writes_pictures(uav: Path, tmp_path: Path) -> None:
    out = tmp_path / "new" / "dir" / "calib.json"  # -o into folders that do not exist
    run = CliRunner().invoke(cli, ["calibrate", str(uav), "--board", "6x5", "--max-rmse", "30", "-o", str(out)])
    assert run.exit_code == 0, run.output
    assert "board found in color in 6 of 6 views, in thermal in 6, in both in 6" in run.stdout
    meta = json.loads(out.read_text())
    assert meta["rmse_thermal_px"] <= 30 and meta["color_size"] == [4056, 3040] and meta["thermal_size"] == [640, 480]
    assert set(meta["models"]) == {"affine", "homography"}
    for picture in ("calib.overlay.png", "calib.detections.png"):
        image = cv2.imread(str(out.parent / picture))
        assert image is not None and image.shape[0] > 200 and image.std() > 10


def test_a_never_seen_board_names_the_camera(uav: Path, tmp_path: Path) -> None:
    """Thermal images of grass alone: the message says thermal found it in 0 views."""
    folder = tmp_path / "pairs"
    (folder / "visible").mkdir(parents=True)
    (folder / "thermal").mkdir()
    blank = cv2.imread(str(uav / "thermal" / "Img11.jpg"), cv2.IMREAD_GRAYSCALE)[:120, :160]
    for name in PAIRS[:3]:
        os.symlink(uav / "visible" / f"{name}.jpg", folder / "visible" / f"{name}.jpg")
        cv2.imwrite(str(folder / "thermal" / f"{name}.png"), cv2.resize(blank, (640, 480)))
    run = CliRunner().invoke(cli, ["calibrate", str(folder), "--board", "6x5", "-o", str(tmp_path / "c.json")])
    assert run.exit_code == 1 and "Traceback" not in run.output
    assert "found in color in 3 of 3 views and thermal in 0 of 3 views" in run.stderr
