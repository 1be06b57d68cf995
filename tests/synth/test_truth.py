"""The truth is right on cases small enough to work out by hand, and the switches do what they say."""

from __future__ import annotations

import numpy as np
import pytest

from uwlpd.meta import CameraModel, RobotVariables
from uwlpd.synth import Phenomena, TrialRenderer, make_rig
from uwlpd.synth.camera import Camera, look_at
from uwlpd.synth.render import draw_ellipsoid, draw_stream, empty_view
from uwlpd.synth.scene import Obj, State
from uwlpd.synth.sensors import counts_to_celsius

from .conftest import tiny_params


def _camera_looking_north() -> Camera:
    """21x21 px, f = 40 px, at (0, -1, 0.5) looking along +y: pixel (10, 10) is the optical axis."""
    model = CameraModel(width=21, height=21, fx=40.0, fy=40.0, cx=10.0, cy=10.0)
    pos = np.array([0.0, -1.0, 0.5])
    return Camera(model, look_at(pos, pos + np.array([0.0, 1.0, 0.0])), pos)


def _stream_state() -> State:
    """A vertical stream of radius 5 cm on the line x = 0, y = 0, from z = -0.5 to 1.5."""
    pts = np.stack([np.zeros(5), np.zeros(5), np.linspace(-0.5, 1.5, 5)], axis=1)
    return State(
        t_s=0.0,
        tilt_deg=0.0,
        source_rotation=np.eye(3),
        source_base_m=np.zeros(3),
        target_center_m=np.zeros(3),
        level_m=0.0,
        stream_m=pts,
        stream_radius_m=np.full(5, 0.05),
        person_m=None,
        hand_m=None,
    )


def test_visible_liquid_is_exactly_where_liquid_is_nearest() -> None:
    # Stream at depth 1 m: column offset du is hit iff |du|/40 / sqrt(1 + (du/40)^2) < 0.05, i.e.
    # |du| <= 2. A ball of radius 5 cm at depth 0.5 m on the axis hides du^2 + dv^2 < 16.16 px^2.
    cam = _camera_looking_north()
    view = empty_view(21, 21)
    draw_stream(view, cam, _stream_state())
    draw_ellipsoid(view, cam, np.array([0.0, -0.5, 0.5]), np.full(3, 0.05), Obj.SKIN)
    du, dv = np.meshgrid(np.arange(21) - 10, np.arange(21) - 10)
    stream = np.abs(du) <= 2
    ball = du**2 + dv**2 <= 16
    assert np.array_equal(np.isfinite(view.liquid_t), stream)
    assert np.array_equal(view.obj == Obj.SKIN, ball)
    assert np.array_equal(view.visible_liquid, stream & ~ball)
    np.testing.assert_allclose(view.liquid_t[10, 10], 1.0 - 0.05, atol=1e-4)


def test_affine_is_exact_at_its_depth_and_off_by_parallax_elsewhere() -> None:
    rig = make_rig()
    depth = 0.7
    affine = rig.affine_at_depth(depth)
    rng = np.random.default_rng(0)
    pix = rng.uniform([100, 100], [540, 380], size=(20, 2))
    cam_pts = np.concatenate(
        [(pix - [rig.color.model.cx, rig.color.model.cy]) / rig.color.model.fx, np.ones((20, 1))], 1
    )
    baseline_m = float(np.hypot(*rig.baseline_m[:2]))
    for z, expect_px in ((depth, 0.0), (0.55, rig.color.model.fx * baseline_m * (1 / 0.55 - 1 / depth))):
        world = rig.color.position_m + (cam_pts * z) @ rig.color.rotation.T
        pc, _ = rig.color.project(world)
        pt, _ = rig.thermal.project(world)
        mapped = np.concatenate([pt, np.ones((20, 1))], 1) @ affine.T
        err = np.linalg.norm(mapped - pc, axis=1)
        assert err.max() == pytest.approx(expect_px, abs=0.35)


def test_trial_truth_is_consistent() -> None:
    r = TrialRenderer(tiny_params(phenomena=Phenomena(late_onset=False, noise=False)))
    frames = list(r.frames())
    liquid = np.stack([f.liquid for f in frames if f.liquid is not None])
    assert liquid.any()
    for f in frames:
        if f.liquid is not None and f.liquid_all is not None and f.depth_mm is not None:
            assert not np.any(f.liquid & ~f.liquid_all)
            assert np.all(f.depth_mm[~f.liquid] > 0)
    no_reading = [
        int((f.liquid & (f.depth_mm == 0)).sum())
        for f in frames
        if f.liquid is not None and f.depth_mm is not None
    ]
    assert max(no_reading) > 0
    truth = r.truth(
        np.array([f.color_stamp_ns for f in frames]), liquid.astype(np.uint8), liquid.astype(np.uint8)
    )
    assert truth.onset_frame == 0


def test_liquid_is_hot_in_registered_thermal() -> None:
    import cv2

    r = TrialRenderer(tiny_params(scale=0.5, phenomena=Phenomena(late_onset=False, noise=False)))
    f = r.frame(10)
    assert f.thermal is not None and f.liquid is not None
    affine = r.rig.affine_at_depth(float(r.rig.color.project(np.zeros(3))[1]))
    temp = counts_to_celsius(f.thermal)
    warped = cv2.warpAffine(temp, affine, (320, 240), flags=cv2.INTER_LINEAR)
    core = cv2.erode(f.liquid.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert core.sum() > 20
    assert np.median(warped[core]) > 45.0
    assert np.median(warped[~f.liquid & (warped > 0)]) < 26.0


def _thermal_max_c(renderer: TrialRenderer) -> float:
    return max(float(counts_to_celsius(f.thermal).max()) for f in renderer.frames() if f.thermal is not None)


def _empty(**variables: object) -> RobotVariables:
    base: dict[str, object] = {
        "arm": "left",
        "source": "mug",
        "target": "pan",
        "fill": 0,
        "trajectory": "dump",
        "motion": "minimal",
        "collection": "new",
    }
    base.update(variables)
    return RobotVariables.model_validate(base)


def test_fill_zero_has_no_liquid_and_nothing_hot() -> None:
    r = TrialRenderer(tiny_params(variables=_empty()))
    frames = list(r.frames())
    assert not any(f.liquid_all.any() for f in frames if f.liquid_all is not None)
    assert r.scene.onset_s is None
    assert _thermal_max_c(r) < 30.0


def test_lid_is_warm_near_the_source_but_not_liquid() -> None:
    r = TrialRenderer(tiny_params(variables=_empty(), phenomena=Phenomena(lid=True)))
    f = r.frame(0)
    assert f.thermal is not None and f.liquid is not None
    temp = counts_to_celsius(f.thermal)
    ys, xs = np.nonzero(temp > 40.0)
    assert ys.size > 0 and not f.liquid.any()
    lid = r.scene.source_pose(0.0)[1] + [0.0, 0.0, r.scene.source.height_m]
    px, _ = r.rig.thermal.project(lid)
    assert np.hypot(xs.mean() - px[0], ys.mean() - px[1]) < 10.0
    meta = r.meta()
    target_depth = float(r.rig.color.project(np.zeros(3))[1])
    assert meta.near_m is not None and meta.near_m < target_depth


def test_spill_is_warm_on_the_table_but_not_liquid() -> None:
    r = TrialRenderer(tiny_params(variables=_empty(), phenomena=Phenomena(spill=True)))
    assert _thermal_max_c(r) > 40.0
    assert not any(f.liquid_all.any() for f in r.frames() if f.liquid_all is not None)


def test_late_onset() -> None:
    late = TrialRenderer(tiny_params(frames=60, phenomena=Phenomena(late_onset=True)))
    early = TrialRenderer(tiny_params(frames=60, phenomena=Phenomena(late_onset=False)))
    assert late.scene.onset_s is not None and late.scene.onset_s > 0.2
    assert early.scene.onset_s == 0.0 or (early.scene.onset_s is not None and early.scene.onset_s < 1 / 30)
    first = late.frame(0)
    assert first.liquid_all is not None and not first.liquid_all.any()


def test_moderate_motion_adds_a_warm_person() -> None:
    minimal = TrialRenderer(tiny_params(variables=_empty()))
    moderate = TrialRenderer(tiny_params(variables=_empty(motion="moderate")))

    def person_px(r: TrialRenderer) -> int:
        f = r.frame(5)
        assert f.thermal is not None
        t = counts_to_celsius(f.thermal)
        return int(((t > 28.0) & (t < 36.0)).sum())

    assert person_px(minimal) == 0 < person_px(moderate)


def test_high_motion_moves_the_target_with_a_warm_hand() -> None:
    r = TrialRenderer(tiny_params(variables=_empty(motion="high")))
    centers = np.stack([r.scene.state(t).target_center_m for t in np.linspace(0, 2, 9)])
    assert np.ptp(centers[:, 0]) > 0.005
    state = r.scene.state(0.5)
    assert state.hand_m is not None
    f = r.frame(3)
    assert f.thermal is not None
    assert (counts_to_celsius(f.thermal) > 31.0).sum() > 0


def test_noise_switch() -> None:
    quiet = TrialRenderer(tiny_params(variables=_empty(), phenomena=Phenomena(noise=False))).frame(1)
    noisy = TrialRenderer(tiny_params(variables=_empty(), phenomena=Phenomena(noise=True))).frame(1)
    assert quiet.depth_mm is not None and noisy.depth_mm is not None
    assert (quiet.depth_mm == 0).sum() == 0 < (noisy.depth_mm == 0).sum()
    assert quiet.rgb is not None and noisy.rgb is not None
    assert not np.array_equal(quiet.rgb, noisy.rgb)
