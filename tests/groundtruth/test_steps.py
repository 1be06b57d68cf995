"""Each ground-truth step alone, on inputs small enough to work out by hand."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from uwlpd.calib.register import register, valid_mask
from uwlpd.errors import GroundTruthError
from uwlpd.groundtruth import GroundTruthParams
from uwlpd.groundtruth.candidates import liquid_candidates
from uwlpd.groundtruth.depth_filter import depth_filter, near_mask
from uwlpd.groundtruth.normalize import (
    detect_onset,
    frame_ranges,
    liquid_mask,
    normalize,
    onset_ranges,
    threshold,
)
from uwlpd.groundtruth.table import (
    backproject,
    drop_table,
    find_target,
    fit_table_plane,
    height_above_plane,
    on_table,
)
from uwlpd.meta import CameraModel


def test_normalize_uses_onset_range_before_onset() -> None:
    temps = np.array([[[20.0, 30.0]], [[20.0, 60.0]], [[30.0, 40.0]]], np.float32)  # (T=3, 1, 2)
    valid = np.ones((1, 2), bool)
    mins, maxs = frame_ranges(temps, valid)
    np.testing.assert_array_equal(mins, [20, 20, 30])
    np.testing.assert_array_equal(maxs, [30, 60, 40])
    assert detect_onset(maxs, 50.0) == 1 and detect_onset(maxs, 70.0) is None
    lo, hi = onset_ranges(mins, maxs, onset=1)
    np.testing.assert_array_equal(lo, [20, 20, 30])
    np.testing.assert_array_equal(hi, [60, 60, 40])
    out = normalize(temps, lo, hi)
    # frame 0 uses frame 1's range [20, 60]: 30 -> 0.25; frame 2 its own [30, 40]: 40 -> 1
    np.testing.assert_allclose(out[:, 0], [[0.0, 0.25], [0.0, 1.0], [0.0, 1.0]])
    expected = [[False, False], [False, True], [False, True]]
    np.testing.assert_array_equal(threshold(out, 0.6)[:, 0], expected)
    np.testing.assert_array_equal(liquid_mask(temps, lo, hi, 0.6)[:, 0], expected)


@pytest.mark.parametrize("dtype", [np.uint16, np.float32])
def test_liquid_mask_equals_threshold_of_normalize(dtype: type) -> None:
    rng = np.random.default_rng(3)
    frames = rng.integers(29000, 33000, (6, 20, 30)).astype(dtype)
    valid = np.ones((20, 30), bool)
    valid[:, :3] = False
    lo, hi = onset_ranges(*frame_ranges(frames, valid), onset=2)
    for level in (0.3, 0.6, 0.9):
        np.testing.assert_array_equal(liquid_mask(frames, lo, hi, level), threshold(normalize(frames, lo, hi), level))


def test_ranges_ignore_invalid_pixels() -> None:
    temps = np.array([[[0.0, 25.0, 35.0]]], np.float32)
    mins, maxs = frame_ranges(temps, np.array([[False, True, True]]))
    assert (mins[0], maxs[0]) == (25.0, 35.0)


@pytest.mark.parametrize("use_onset", [True, False])
@pytest.mark.parametrize("onset_frame", [None, 3, 7])
def test_one_pass_equals_the_pure_steps(use_onset: bool, onset_frame: int | None) -> None:
    """Register, normalize and threshold in one pass: the same as composing the pure steps."""
    rng = np.random.default_rng(1)
    thermal = rng.normal(29_815, 150, (10, 24, 32)).astype(np.uint16)  # ~25 C counts
    thermal[5:, 8:12, 10:16] = 32_915  # 56 C water from frame 5 on
    thermal[:, 20:, :6] = 30_815  # a 35 C hand
    affine = np.array([[1.02, 0.01, 1.5], [-0.01, 0.98, -1.0]])
    valid = valid_mask(affine, (32, 24), (30, 22))
    params = GroundTruthParams(use_onset=use_onset)
    found = liquid_candidates(thermal, affine, valid, params, onset_frame=onset_frame)
    registered = register(thermal, affine, (30, 22))
    mins, maxs = frame_ranges(registered, valid)
    onset = onset_frame if onset_frame is not None else detect_onset(maxs * 0.01 - 273.15, 50.0)
    assert found.onset == onset and (onset_frame is not None or onset == 5)
    lo, hi = onset_ranges(mins, maxs, onset) if use_onset else (mins, maxs)
    np.testing.assert_array_equal(found.liquid, liquid_mask(registered, lo, hi, 0.6) & valid)
    assert (found.liquid[7:].reshape(3, -1).sum(axis=1) >= 12).all()  # the 4x6 px of water, once it is there


def test_depth_filter() -> None:
    depth = np.array([[0, 400, 600, 800, 0]], np.uint16)
    liquid = np.ones((1, 5), bool)
    # the pixel without a reading beside the near one is its lost edge; the one beside 800 mm is not
    np.testing.assert_array_equal(near_mask(depth, 0.5), [[True, True, False, False, False]])
    np.testing.assert_array_equal(depth_filter(liquid, depth, 0.7), [[False, False, False, True, True]])
    assert depth_filter(liquid, depth, None) is liquid


CAMERA = CameraModel(width=64, height=48, fx=60.0, fy=60.0, cx=31.5, cy=23.5)


def tilted_table(distance_m: float = 0.8, tilt_deg: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    """Depth (mm) of a plane through (0, 0, distance) with normal tilted about the x axis."""
    t = np.radians(tilt_deg)
    normal = np.array([0.0, -np.cos(t), -np.sin(t)])  # faces the camera, y is down
    d = -normal @ np.array([0.0, 0.0, distance_m])
    v, u = np.mgrid[0:48, 0:64]
    rays = np.stack([(u - CAMERA.cx) / CAMERA.fx, (v - CAMERA.cy) / CAMERA.fy, np.ones_like(u, float)], -1)
    z = -d / (rays @ normal)
    return np.where(z > 0, np.round(z * 1000), 0).astype(np.uint16), np.append(normal, d)


def test_plane_fit_and_height_on_a_known_plane() -> None:
    depth, truth = tilted_table()
    fit = fit_table_plane(depth, CAMERA, GroundTruthParams())
    assert fit.inlier_fraction > 0.99
    assert abs(fit.plane[:3] @ truth[:3]) > 0.9999 and fit.plane[3] > 0
    height = height_above_plane(depth, CAMERA, fit.plane)
    assert np.nanmax(np.abs(height)) < 0.002  # mm rounding only
    box = depth.copy()
    box[10:20, 30:40] -= 50  # 5 cm nearer along z: height = 0.05 * -(n . (u', v', 1))
    height = height_above_plane(box, CAMERA, fit.plane)
    v, u = np.mgrid[10:20, 30:40]
    rays = np.stack([(u - CAMERA.cx) / CAMERA.fx, (v - CAMERA.cy) / CAMERA.fy, np.ones(u.shape)], -1)
    np.testing.assert_allclose(height[10:20, 30:40], -0.05 * (rays @ truth[:3]), atol=0.002)
    assert not on_table(height, 0.01)[10:20, 30:40].any() and on_table(height, 0.01)[30:40].all()


def test_plane_fit_refuses_a_scene_without_a_plane() -> None:
    rng = np.random.default_rng(1)
    depth = rng.integers(300, 3000, (48, 64)).astype(np.uint16)
    with pytest.raises(GroundTruthError, match="min_plane_inliers"):
        fit_table_plane(depth, CAMERA, GroundTruthParams(), where="trial 'x'")
    with pytest.raises(GroundTruthError, match="only 0 pixels have depth"):
        fit_table_plane(np.zeros((48, 64), np.uint16), CAMERA, GroundTruthParams())


def test_target_keep_region_and_table_drop() -> None:
    """A box standing on the plane: its hull and the band above it keep liquid; the table drops it."""
    depth, truth = tilted_table()
    params = GroundTruthParams(cluster_stride_px=1, lip_margin_px=1, cluster_min_points=3)
    scene = depth.copy()
    scene[26:34, 20:30] -= 60  # an object standing on the table, ~2-3 cm tall
    target = find_target(scene, CAMERA, truth, params)
    assert target is not None
    x0, y0, x1, y1 = target.box
    assert (x0, x1) == (20, 29) and 26 <= y0 <= 28 and 32 <= y1 <= 33
    assert target.keep[0:y0, x0:x1 + 1].all()  # the band above: the falling stream
    assert target.keep[y0:y1 + 1, x0:x1 + 1].all() and not target.keep[40:, :].any()
    liquid = np.zeros((48, 64), bool)
    liquid[5, 25] = liquid[40, 10] = liquid[30, 25] = True  # above the lip, on the table, in the box
    drop_table(liquid, scene, CAMERA, truth, target, params)
    assert liquid[5, 25] and not liquid[40, 10] and liquid[30, 25]
    assert find_target(depth, CAMERA, truth, params) is None  # a bare table has no target


def test_plane_on_real_rgbd_frames(shared_data: Path) -> None:
    """The dominant plane of real PrimeSense frames (a floor), checked against a numpy SVD fit."""
    folder = shared_data / "rgbd-primesense"
    camera = CameraModel(width=640, height=480, fx=525.0, fy=525.0, cx=319.5, cy=239.5)
    for name in ("00000.png", "00004.png"):
        depth = cv2.imread(str(folder / "depth" / name), cv2.IMREAD_UNCHANGED)
        assert depth.dtype == np.uint16
        fit = fit_table_plane(depth, camera, GroundTruthParams(min_plane_inliers=0.1))
        points, _ = backproject(depth, camera)
        distance = points @ fit.plane[:3] + fit.plane[3]
        inliers = points[np.abs(distance) < GroundTruthParams().plane_distance_m]
        assert 0.15 < fit.inlier_fraction < 0.5 and len(inliers) / len(points) > 0.2
        centred = inliers - inliers.mean(axis=0)
        normal = np.linalg.svd(centred, full_matrices=False)[2][-1]
        angle = np.degrees(np.arccos(min(1.0, abs(float(normal @ fit.plane[:3])))))
        assert angle < 0.5
        assert abs(fit.plane[1]) > 0.99  # the floor: its normal is the camera's vertical
