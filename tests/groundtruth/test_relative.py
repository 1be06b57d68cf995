"""Ground truth on relative counts: the onset by relative criteria, and labels that do not depend on
the counts' scale."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uwlpd.calib.register import register
from uwlpd.groundtruth import GroundTruthInputs, GroundTruthParams, ground_truth
from uwlpd.groundtruth.candidates import liquid_candidates
from uwlpd.groundtruth.normalize import relative_onset
from uwlpd.ingest.trial import ConvertedTrial, convert_recording
from uwlpd.meta.calibration import Calibration, CalibrationMeta
from uwlpd.meta.radiometry import CENTIKELVIN, RELATIVE, ThermalRadiometry
from uwlpd.synth.robot import random_trial_params, write_robot_trial
from uwlpd.synth.truth import load_truth

IDENTITY = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def test_relative_onset_by_hand() -> None:
    mins = np.array([20.0, 21, 20, 19, 20])
    maxs = np.array([30.0, 30, 40, 57, 60])
    # lo = median(mins) = 20, top = 60: the onset is the first max above 20 + 0.8 * 40 = 52 -> frame 3;
    # it rose: 60 - 30 = 30 > 0.1 * 40
    assert relative_onset(mins, maxs, 0.8, 0.1) == 3
    assert relative_onset(mins, maxs, 0.5, 0.1) == 3  # above 20 + 0.5 * 40 = 40: frame 2 is 40, not above
    assert relative_onset(mins, maxs, 0.4, 0.1) == 2  # above 36
    assert relative_onset(mins * 0.37 + 1200, maxs * 0.37 + 1200, 0.8, 0.1) == 3  # any increasing affine map
    assert relative_onset(mins, maxs, 0.8, 0.8) is None  # rose 30 < 0.8 * 40: nothing hotter entered
    assert relative_onset(mins, np.full(5, 30.0), 0.8, 0.1) is None  # hottest from the first frame on
    assert relative_onset(np.full(3, 5.0), np.full(3, 5.0), 0.8, 0.1) is None  # a flat scene


def hand_frames() -> np.ndarray:
    """(4, 4, 4) uint16: background 100, a warm spot 110 in frames 0-1, a hot pixel 200 in 2-3."""
    frames = np.full((4, 4, 4), 100, np.uint16)
    frames[:2, 0, 0] = 110
    frames[2:, 2, 2] = 200
    frames[3, 1, 2] = 170
    return frames


def test_candidates_on_relative_counts_by_hand() -> None:
    valid = np.ones((4, 4), bool)
    params = GroundTruthParams()
    found = liquid_candidates(hand_frames(), IDENTITY, valid, params, radiometry=RELATIVE)
    # mins 100, maxs 110 110 200 200: onset where max > 100 + 0.8 * 100 = 180 -> frame 2. The cut of
    # frames 2-3 is floor(100 + 0.6 * 100) = 160; frames 0-1 use frame 2's range, so 110 is no liquid
    assert found.onset == 2
    np.testing.assert_array_equal(found.cut, [160, 160, 160, 160])
    expected = np.zeros((4, 4, 4), bool)
    expected[2:, 2, 2] = True
    expected[3, 1, 2] = True  # 170 > 160
    np.testing.assert_array_equal(found.liquid, expected)
    # read as centikelvin the same counts are near 0 K: no onset at 50 C, so no liquid
    as_ck = liquid_candidates(hand_frames(), IDENTITY, valid, params, radiometry=CENTIKELVIN)
    assert as_ck.onset is None and not as_ck.liquid.any()
    # a given onset overrides detection; without use_onset every frame is cut at its own range
    given = liquid_candidates(hand_frames(), IDENTITY, valid, params, radiometry=RELATIVE, onset_frame=3)
    assert given.onset == 3 and given.liquid[:2].sum() == 0 and given.liquid[2:].sum() == 3
    free = liquid_candidates(hand_frames(), IDENTITY, valid, params.model_copy(update={"use_onset": False}),
                             radiometry=RELATIVE)
    assert free.liquid[0, 0, 0] and free.cut[0] == 106  # floor(100 + 0.6 * 10)


def test_an_empty_scene_has_no_relative_onset() -> None:
    frames = hand_frames()
    frames[2:] = frames[0]  # the warm spot stays the hottest thing: nothing hotter entered
    found = liquid_candidates(frames, IDENTITY, np.ones((4, 4), bool), GroundTruthParams(), radiometry=RELATIVE)
    assert found.onset is None and not found.liquid.any()


# -- a synthetic trial, its counts rescaled ----------------------------------------------

SCALE, FRAMES = 0.5, 40
GAIN, BIAS = 0.37, 1200.0
"""The rescaling: relative counts = round(centikelvin counts * 0.37 + 1200)."""
TOLERANCE_COUNTS = 12
"""How near (centikelvin counts) a pixel must be to its frame's cut to flip. Rounding the rescaled
counts moves a pixel by <= 0.5 new counts; registering them (bilinear, rounded) by <= 1; each
frame's min and max move by <= 1, so its cut lo + 0.6 (hi - lo) by <= 1, and the floor of the cut
by 1 more: <= 3.5 new counts = 9.5 old ones, plus the original's own rounding (0.5) and floor (1)."""


@pytest.fixture(scope="module")
def trial(tmp_path_factory: pytest.TempPathFactory) -> tuple[ConvertedTrial, CalibrationMeta]:
    out = tmp_path_factory.mktemp("relative")
    params = random_trial_params(0, 2, frames=FRAMES, scale=SCALE)
    params = params.model_copy(update={"variables": params.variables.model_copy(
        update={"fill": 90, "trajectory": "dump", "motion": "minimal"})})
    recording = write_robot_trial(out, params)
    truth = load_truth(Path(recording) / "truth.npz")
    calibration = CalibrationMeta(
        calibration_id="truth", affine=truth.affine_thermal_to_color.tolist(), rmse_px=0.0,
        parallax_px_m=None if truth.parallax_px_m is None else truth.parallax_px_m.tolist(),
        reference_depth_m=truth.affine_depth_m, color_size=[int(640 * SCALE), int(480 * SCALE)],
        thermal_size=[int(640 * SCALE), int(512 * SCALE)], source="generator truth",
    )
    return convert_recording(str(recording), calibration), calibration


def labels(converted: ConvertedTrial, calibration: CalibrationMeta, counts: np.ndarray,
           radiometry: ThermalRadiometry) -> tuple[np.ndarray, int | None]:
    assert converted.meta.color_camera is not None
    inputs = GroundTruthInputs(depth_mm=converted.arrays["depth"], thermal=counts,
                               thermal_map=Calibration(calibration).map, camera=converted.meta.color_camera,
                               radiometry=radiometry)
    result = ground_truth(inputs)
    return result.liquid.astype(bool), result.onset


def test_rescaled_relative_counts_give_the_same_labels(trial: tuple[ConvertedTrial, CalibrationMeta]) -> None:
    """Steps 2-3 compare each pixel with lo + 0.6 (hi - lo) of its frame, and the relative onset with
    lo + 0.8 (top - lo): with real numbers any increasing affine map of the counts keeps every label.
    The counts are integers, so rounding can flip only pixels within TOLERANCE_COUNTS of their cut."""
    converted, calibration = trial
    original = np.asarray(converted.arrays["thermal"])
    rescaled = np.rint(original * GAIN + BIAS).astype(np.uint16)
    assert converted.meta.quality is not None and converted.meta.quality.onset_frame is not None
    centikelvin, onset_c = labels(converted, calibration, original, CENTIKELVIN)
    relative, onset_r = labels(converted, calibration, rescaled, RELATIVE)
    assert onset_c == onset_r == converted.meta.quality.onset_frame
    np.testing.assert_array_equal(centikelvin, np.asarray(converted.arrays["labels/liquid"]).astype(bool))
    differ = centikelvin != relative
    assert centikelvin.sum() > 5000 and differ.sum() <= 1e-3 * centikelvin.sum()
    # where the one-pass candidates differ (2 pixels of this trial), the original registered value lies
    # at its frame's cut
    affine = np.asarray(calibration.affine)
    valid = np.asarray(converted.arrays["labels/valid"][0]).astype(bool)
    params = GroundTruthParams()
    a = liquid_candidates(original, affine, valid, params, radiometry=CENTIKELVIN)
    b = liquid_candidates(rescaled, affine, valid, params, radiometry=RELATIVE)
    assert a.onset == b.onset
    np.testing.assert_allclose(b.cut[a.onset:], a.cut[a.onset:] * GAIN + BIAS, atol=3.0)
    size = (valid.shape[1], valid.shape[0])
    flipped = np.flatnonzero((a.liquid != b.liquid).reshape(len(a.liquid), -1).any(axis=1))
    for t in flipped:
        values = register(original[t], affine, size)[a.liquid[t] != b.liquid[t]].astype(float)
        assert np.all(np.abs(values - a.cut[t]) <= TOLERANCE_COUNTS), (t, values, a.cut[t])
