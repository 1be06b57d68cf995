"""Lens models: camera files, the distortion round trip, and a synthetic thermal lens with barrel
distortion (k1 = -0.3) whose map must come back with the lens estimated or given."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from uwlpd.calib.calibrate import CalibrationParams, calibrate_path
from uwlpd.calib.fit import apply_affine
from uwlpd.calib.lens import read_camera_yaml
from uwlpd.calib.register import register, valid_mask
from uwlpd.errors import CalibrationError
from uwlpd.meta.calibration import Calibration
from uwlpd.meta.geometry import Lens, ThermalMap
from uwlpd.synth.calibration import BoardRecordingParams, thermal_lens, write_calibration_recording
from uwlpd.synth.camera import make_rig
from uwlpd.synth.truth import Truth, load_truth

K = np.array([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]])
BARREL = dict(thermal_k1=-0.3, poses=8, frames_per_pose=1, gap_frames=0, tilt_deg=25.0, spread=1.8)


def test_undistort_inverts_distort() -> None:
    lens = Lens(K, np.array([-0.3, 0.08, 0.001, -0.0005, 0.0]))
    pts = np.array([[0.0, 0.0], [639.0, 479.0], [320.0, 240.0], [100.0, 400.0]])
    np.testing.assert_allclose(lens.distort(lens.undistort(pts)), pts, atol=1e-6)
    # barrel distortion pulls the image corner inwards: undistorted, it lies further out
    corner = lens.undistort(pts[:1])[0]
    assert corner[0] < 0 and corner[1] < 0
    assert Lens(K, np.zeros(5)).undistort(pts) is not pts and not Lens(K, np.zeros(5)).distorted


def test_map_with_lenses_round_trips() -> None:
    thermal = Lens(K * [[0.8], [0.8], [1]], np.array([-0.25, 0.0, 0.0, 0.0, 0.0]))
    color = Lens(K, np.array([0.05, 0.0, 0.0, 0.0, 0.0]))
    mapping = ThermalMap(np.array([[1.1, 0.01, 5.0], [-0.02, 1.08, -3.0]]), np.array([2.0, -6.0]), 0.6,
                         thermal_lens=thermal, color_lens=color)
    pts = np.array([[10.0, 12.0], [300.0, 200.0], [500.0, 30.0]])
    inverse_depth = np.array([1 / 0.5, 1 / 0.6, 1 / 0.8])
    np.testing.assert_allclose(mapping.to_thermal(mapping.to_color(pts, inverse_depth), inverse_depth), pts, atol=1e-4)
    assert not mapping.is_affine
    # at the reference depth, registering an image samples it where to_thermal says
    grid_x, grid_y = mapping.sample_grid((64, 48))
    expected = mapping.to_thermal(np.array([[17.0, 9.0]]))[0]
    assert (grid_x[9, 17], grid_y[9, 17]) == pytest.approx((expected[0], expected[1]), abs=1e-3)


def test_register_through_a_lens_uses_the_grid() -> None:
    """A frame whose value is its own x coordinate comes back as the thermal x of each color pixel."""
    lens = Lens(np.array([[60.0, 0, 40.0], [0, 60.0, 30.0], [0, 0, 1]]), np.array([-0.2, 0, 0, 0, 0]))
    mapping = ThermalMap(np.array([[1.0, 0.0, 15.0], [0.0, 1.0, 10.0]]), thermal_lens=lens)
    frame = np.tile(np.arange(80, dtype=np.float32), (60, 1))
    out = register(frame, mapping, (80, 60))
    valid = valid_mask(mapping, (80, 60), (80, 60))
    map_x, _ = mapping.sample_grid((80, 60))
    np.testing.assert_allclose(out[valid], map_x[valid], atol=1e-3)
    assert 0.5 < valid.mean() < 0.95  # the shifted view leaves the top-left corner unseen
    assert not valid[0, 0] and valid[-1, -1]


def test_opencv_camera_file(shared_data: Path) -> None:
    lens = read_camera_yaml(str(shared_data / "opencv-stereo-chessboard" / "left_intrinsics.yml"))
    assert (lens.width, lens.height, lens.source) == (640, 480, "file")
    assert lens.fx == pytest.approx(535.91573396163199) and lens.cy == pytest.approx(235.57082909788173)
    assert lens.distortion[0] == pytest.approx(-0.26637260909660682) and len(lens.distortion) == 5


def test_ros_camera_file(tmp_path: Path) -> None:
    path = tmp_path / "thermal.yaml"
    path.write_text(yaml.safe_dump({
        "image_width": 640, "image_height": 512, "camera_name": "lwir",
        "camera_matrix": {"rows": 3, "cols": 3, "data": [700.0, 0, 321.0, 0, 701.0, 255.0, 0, 0, 1]},
        "distortion_model": "plumb_bob",
        "distortion_coefficients": {"rows": 1, "cols": 5, "data": [-0.3, 0.1, 0, 0, 0]},
    }))
    lens = read_camera_yaml(str(path), (640, 512))
    assert (lens.fx, lens.fy, lens.cx, lens.cy) == (700.0, 701.0, 321.0, 255.0)
    assert lens.distortion == [-0.3, 0.1, 0.0, 0.0, 0.0]
    with pytest.raises(CalibrationError, match=r"thermal\.yaml: the camera file is for 640x512 images, these are 320"):
        read_camera_yaml(str(path), (320, 256))
    path.write_text("image_width: 640\n")
    with pytest.raises(CalibrationError, match="needs image_width, image_height and a 3x3 camera_matrix"):
        read_camera_yaml(str(path))


@pytest.fixture(scope="module")
def barrel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("barrel")
    return write_calibration_recording(out, BoardRecordingParams(recording_id="barrel", **BARREL))  # type: ignore[arg-type]


def map_error_px(calibration: Calibration, truth: Truth) -> float:
    """RMS distance, color px, between the fitted and the true map over a 9x9 grid of raw thermal
    pixels spanning the whole thermal image (corners included), at the map's reference depth."""
    lens = thermal_lens(make_rig(1.0), BoardRecordingParams(**BARREL))  # type: ignore[arg-type]
    w, h = calibration.meta.thermal_size
    probe = np.stack(np.meshgrid(np.linspace(0, w - 1, 9), np.linspace(0, h - 1, 9)), -1).reshape(-1, 2)
    depth = calibration.map.reference_depth_m or truth.affine_depth_m
    assert truth.parallax_px_m is not None
    true_affine = truth.affine_thermal_to_color.copy()
    true_affine[:, 2] += truth.parallax_px_m * (1 / depth - 1 / truth.affine_depth_m)
    expected = apply_affine(true_affine, lens.undistort(probe))
    fitted = calibration.map.to_color(probe, np.full(len(probe), 1 / depth))
    return float(np.sqrt(np.mean(np.sum((fitted - expected) ** 2, axis=1))))


def test_barrel_distortion_with_and_without_the_lens(barrel: Path) -> None:
    truth = load_truth(barrel / "truth.npz")
    given = calibrate_path(str(barrel))  # the recording's CameraInfo carries k1
    estimated = calibrate_path(str(barrel), CalibrationParams(estimate_lenses=("thermal",)))
    without = calibrate_path(str(barrel), CalibrationParams(camera_info=False))
    assert given.meta.thermal_lens is not None and given.meta.thermal_lens.source == "camera_info"
    assert estimated.meta.thermal_lens is not None and estimated.meta.thermal_lens.source == "estimated"
    assert estimated.meta.thermal_lens.distortion[0] == pytest.approx(-0.3, abs=0.01)
    assert without.meta.thermal_lens is None
    errors = {name: map_error_px(c, truth) for name, c in
              (("given", given), ("estimated", estimated), ("without", without))}
    print("map error over the thermal image, color px RMS:", {k: round(v, 3) for k, v in errors.items()})
    assert errors["given"] <= 0.5 and errors["estimated"] <= 0.5
    assert errors["without"] > 5.0  # the affine alone cannot follow the lens into the corners
    # the corners it was fitted on hide it: the residual there stays small
    assert without.meta.rmse_thermal_px is not None and without.meta.rmse_thermal_px < 2.0


def test_too_few_views_for_a_lens_warn(barrel: Path) -> None:
    with pytest.warns(UserWarning, match="lens is estimated from 2 view"):
        result = calibrate_path(str(barrel), CalibrationParams(estimate_lenses=("thermal",), every=4, min_frames=2))
    assert result.report is not None and any("2 view" in w for w in result.report.warnings)


def test_a_lens_for_other_images_is_refused(barrel: Path) -> None:
    wrong = read_camera_yaml_like(640, 480)
    with pytest.raises(CalibrationError, match=r"thermal lens \(file\) is for 640x480 images, the views are 640x512"):
        calibrate_path(str(barrel), lenses={"thermal": wrong})


def read_camera_yaml_like(width: int, height: int) -> object:
    from uwlpd.meta.calibration import LensMeta

    return LensMeta(width=width, height=height, fx=500.0, fy=500.0, cx=width / 2, cy=height / 2,
                    distortion=[-0.1, 0.0, 0.0, 0.0, 0.0], source="file")


def test_registration_through_the_stored_lens(barrel: Path) -> None:
    """The stored calibration's map is what registration uses: the board found again in a
    thermal frame registered at each pixel's depth lies on the color corners (within a pixel);
    registered without the lens it does not."""
    from uwlpd.calib.detect import find_thermal_corners, orient_like
    from uwlpd.calib.register import BoxRegistration
    from uwlpd.calib.sources import board_frames

    result = calibrate_path(str(barrel))
    view = result.meta.frames_used[0]
    frame = next(f for f in board_frames(str(barrel)) if f.name == view)
    _, pc = result.view_points(view)
    color_size = (frame.color.shape[1], frame.color.shape[0])
    errors = {}
    no_lens = ThermalMap(result.map.affine, result.map.parallax, result.map.reference_depth_m)
    assert frame.depth is not None
    for name, mapping in (("lens", result.map), ("affine", no_lens)):
        whole = (0, 0, *color_size)
        warped = BoxRegistration(np.asarray(frame.thermal, np.float32), frame.depth, mapping, whole).values
        found = find_thermal_corners(warped, result.meta.board)
        assert found is not None, name
        found = orient_like(found, pc, result.meta.board)
        errors[name] = float(np.sqrt(np.mean(np.sum((found - pc) ** 2, axis=1))))
    assert errors["lens"] < 1.0 < errors["affine"], errors


def test_no_ghost_beyond_the_lens_fold() -> None:
    """Strong barrel distortion turns back past its fold radius: points beyond it are not imaged,
    so color pixels far outside the thermal view are not 'seen' through the fold."""
    lens = Lens(np.array([[686.0, 0, 320.0], [0, 686.0, 256.0], [0, 0, 1]]), np.array([-0.6, 0, 0, 0, 0]))
    assert lens.fold_radius() == pytest.approx(np.sqrt(1 / 1.8), abs=1e-3)
    far = np.array([[320.0 - 686.0 * 1.2, 256.0]])  # normalized radius 1.2, beyond the fold (0.745)
    assert np.isnan(lens.distort(far)).all()
    mapping = ThermalMap(np.array([[1.0, 0.0, 320.0], [0.0, 1.0, 0.0]]), thermal_lens=lens)  # a 1280-wide color view
    valid = valid_mask(mapping, (640, 512), (1280, 512))
    assert not valid[256, :40].any()  # left edge of the color view: 640 px left of the thermal centre
    assert valid[256, 640]


def test_bad_camera_files_are_typed_errors(tmp_path: Path) -> None:
    broken = tmp_path / "broken.yml"
    broken.write_text("%YAML:1.0\n---\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   data: [1, 2\n")
    with pytest.raises(CalibrationError, match=r"broken\.yml: not a readable OpenCV YAML file"):
        read_camera_yaml(str(broken))
    base = {"image_width": 64, "image_height": 48,
            "camera_matrix": {"data": [50.0, 0, 32.0, 0, 50.0, 24.0, 0, 0, 1]}}
    odd = tmp_path / "odd.yaml"
    odd.write_text(yaml.safe_dump({**base, "distortion_coefficients": {"data": [-0.1, 0.0, 0.0]}}))
    with pytest.raises(CalibrationError, match=r"odd\.yaml: 3 distortion coefficients; OpenCV's model takes 0, 4, 5"):
        read_camera_yaml(str(odd))
    fisheye = tmp_path / "fisheye.yaml"
    fisheye.write_text(yaml.safe_dump({**base, "distortion_model": "equidistant",
                                       "distortion_coefficients": {"data": [0.1, 0.0, 0.0, 0.0]}}))
    with pytest.raises(CalibrationError, match="distortion_model 'equidistant' is not supported"):
        read_camera_yaml(str(fisheye))


def test_a_file_and_an_estimate_for_one_lens_conflict(barrel: Path) -> None:
    given = read_camera_yaml_like(640, 512)
    with pytest.raises(CalibrationError, match="given by a camera file and asked to be estimated"):
        calibrate_path(str(barrel), CalibrationParams(estimate_lenses=("thermal",)), lenses={"thermal": given})
