"""Ground truth against the generator's truth: accuracy, and every step earning its place.

Each phenomenon is switched on alone in a small synthetic trial (half size, 90 frames); the
pipeline runs with and without the step that exists for it, using a calibration computed
from a synthetic board recording.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from uwlpd.calib.calibrate import calibrate_path
from uwlpd.groundtruth import GroundTruthParams
from uwlpd.ingest.trial import convert_recording
from uwlpd.meta.calibration import Calibration
from uwlpd.synth.calibration import BoardRecordingParams, write_calibration_recording
from uwlpd.synth.robot import random_trial_params, write_robot_trial
from uwlpd.synth.scene import Phenomena
from uwlpd.synth.truth import load_truth

SCALE, FRAMES = 0.5, 90

SCENES = {
    "plain": ({"late_onset": True, "noise": True}, {}),
    "spill": ({"late_onset": True, "noise": True, "spill": True}, {}),
    "lid": ({"late_onset": True, "noise": True, "lid": True}, {}),
    "person": ({"late_onset": True, "noise": True}, {"motion": "moderate"}),
    "empty": ({"late_onset": True, "noise": True}, {"fill": 0}),
    "moving": ({"late_onset": True, "noise": True}, {"motion": "high", "target": "pan"}),
    "mug": ({"late_onset": True, "noise": True}, {"source": "mug", "target": "tan_mug"}),
}


@dataclass
class Scene:
    recording: Path
    truth: np.ndarray  # (T, H, W) bool, on the trial's frames


@pytest.fixture(scope="module")
def calibration(tmp_path_factory: pytest.TempPathFactory) -> Calibration:
    board = write_calibration_recording(tmp_path_factory.mktemp("board"), BoardRecordingParams(scale=SCALE, poses=6))
    return calibrate_path(str(board))


@pytest.fixture(scope="module")
def scenes(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("scenes")
    paths = {}
    for i, (name, (phenomena, variables)) in enumerate(SCENES.items()):
        params = random_trial_params(i, 7, frames=FRAMES, scale=SCALE, phenomena=Phenomena(**phenomena))
        update = {"source": "cup", "target": "bowl", "fill": 90, "trajectory": "dump", "motion": "minimal", **variables}
        params = params.model_copy(update={"trial_id": f"scene-{name}",
                                           "variables": params.variables.model_copy(update=update)})
        paths[name] = write_robot_trial(out, params)
    return paths


def labels(recording: Path, calibration: Calibration, **params: object) -> tuple[np.ndarray, np.ndarray]:
    """(predicted, true) visible-liquid masks on the trial's frames."""
    converted = convert_recording(str(recording), calibration.meta, GroundTruthParams(**params))  # type: ignore[arg-type]
    return _with_truth(recording, converted.arrays)


def _with_truth(recording: Path, arrays: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    converted_time = np.asarray(arrays["time_ns"])
    truth = load_truth(recording / "truth.npz")
    index = np.searchsorted(truth.color_stamp_ns, converted_time)
    assert (truth.color_stamp_ns[index] == converted_time).all()
    assert truth.liquid is not None
    return np.asarray(arrays["labels/liquid"]).astype(bool), truth.liquid[index].astype(bool)


def mean_iou(pred: np.ndarray, true: np.ndarray) -> float:
    """Mean IoU over the frames that have liquid in the truth."""
    frames = np.flatnonzero(true.reshape(len(true), -1).any(axis=1))
    assert frames.size > 0
    return float(np.mean([(pred[t] & true[t]).sum() / (pred[t] | true[t]).sum() for t in frames]))


def pooled_iou(pred: np.ndarray, true: np.ndarray) -> float:
    """IoU of all frames together (false liquid in frames without liquid counts too)."""
    return float((pred & true).sum() / max((pred | true).sum(), 1))


def test_accuracy_against_the_truth(scenes: dict[str, Path], calibration: Calibration) -> None:
    """Every scene with liquid, each phenomenon with its step: cups into a bowl or a pan, and a
    mug into a mug (a small pool, a quarter of its liquid in the stream)."""
    ious = {}
    for scene in ("plain", "spill", "lid", "person", "moving", "mug"):
        pred, true = labels(scenes[scene], calibration)
        ious[scene] = mean_iou(pred, true)
        no_liquid = ~true.reshape(len(true), -1).any(axis=1)
        assert no_liquid.any() and float((~pred[no_liquid]).mean()) >= 0.999  # before onset: (almost) empty
    # measured 0.92-0.96 and 0.87 for the mug at half size (docs/pipeline.md): the misses are 1 px edges
    assert np.mean(list(ious.values())) >= 0.90 and min(ious.values()) >= 0.85, ious


def test_registration_at_depth_earns_its_place(scenes: dict[str, Path], calibration: Calibration) -> None:
    """The 2 cm baseline: with the affine alone the pool's image is a pixel off and the thermal
    camera's view over the container's front lip is labelled as liquid on the lip."""
    assert calibration.meta.parallax_px_m is not None
    for scene in ("plain", "mug"):
        with_step = mean_iou(*labels(scenes[scene], calibration))
        without = mean_iou(*labels(scenes[scene], calibration, use_parallax=False))
        assert without < with_step - 0.01


def test_empty_trial_is_empty(scenes: dict[str, Path], calibration: Calibration) -> None:
    pred, true = labels(scenes["empty"], calibration)
    assert not true.any()
    assert float((pred == true).mean()) >= 0.99 and not pred.any()
    without, _ = labels(scenes["empty"], calibration, use_onset=False)
    assert float((without == true).mean()) < 0.99  # without onset the warmest things become "liquid"


def test_table_removal_earns_its_place(scenes: dict[str, Path], calibration: Calibration) -> None:
    base = mean_iou(*labels(scenes["plain"], calibration))
    with_step = mean_iou(*labels(scenes["spill"], calibration))
    without = mean_iou(*labels(scenes["spill"], calibration, use_table=False))
    assert without < with_step - 0.1 and with_step >= base - 0.02


def test_depth_filter_earns_its_place(scenes: dict[str, Path], calibration: Calibration) -> None:
    base = mean_iou(*labels(scenes["plain"], calibration))
    with_step = mean_iou(*labels(scenes["lid"], calibration))
    without = mean_iou(*labels(scenes["lid"], calibration, use_depth_filter=False))
    assert without < with_step - 0.05 and with_step >= base - 0.02


@pytest.mark.parametrize("scene", ["plain", "person"])
def test_onset_earns_its_place(scenes: dict[str, Path], calibration: Calibration, scene: str) -> None:
    """Late onset, alone and with a warm person in the background: frames before the liquid."""
    with_step = pooled_iou(*labels(scenes[scene], calibration))
    without = pooled_iou(*labels(scenes[scene], calibration, use_onset=False))
    assert without < with_step - 0.05
    assert with_step >= pooled_iou(*labels(scenes["plain"], calibration)) - 0.02


def test_finding_a_moving_target_earns_its_place(scenes: dict[str, Path], calibration: Calibration) -> None:
    """A hand slides a shallow pan: its liquid lies near the table plane, so the table step keeps
    it only inside the target's hull, which must follow the pan."""
    with_step = mean_iou(*labels(scenes["moving"], calibration))
    without = mean_iou(*labels(scenes["moving"], calibration, track_target=False))
    assert without < with_step - 0.1 and with_step >= 0.86
