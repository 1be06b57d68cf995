"""Tiny synthetic recordings and a calibration made from the generator's true affine."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from uwlpd.meta.calibration import CalibrationMeta
from uwlpd.synth.robot import random_trial_params, write_robot_trial
from uwlpd.synth.truth import load_truth

SCALE = 0.25
FRAMES = 14


def write_trials(out: Path, count: int, fmt: str = "mcap", seed: int = 5) -> list[Path]:
    """``count`` tiny trials with liquid (fill 90, dump) under ``out``."""
    paths = []
    for i in range(count):
        params = random_trial_params(i, seed, frames=FRAMES, scale=SCALE)
        params = params.model_copy(update={"variables": params.variables.model_copy(
            update={"fill": 90, "trajectory": "dump", "motion": "minimal"})})
        paths.append(write_robot_trial(out, params, fmt=fmt))
    return paths


def truth_calibration(trial_dir: Path, path: Path) -> Path:
    """calib.json holding the generator's true thermal->color affine and parallax of ``trial_dir``."""
    truth = load_truth(trial_dir / "truth.npz")
    meta = CalibrationMeta(
        calibration_id="truth", affine=truth.affine_thermal_to_color.tolist(), rmse_px=0.0,
        parallax_px_m=None if truth.parallax_px_m is None else truth.parallax_px_m.tolist(),
        reference_depth_m=truth.affine_depth_m,
        color_size=[int(640 * SCALE), int(480 * SCALE)], thermal_size=[int(640 * SCALE), int(512 * SCALE)],
        source="generator truth",
    )
    path.write_text(json.dumps(meta.model_dump(mode="json")))
    return path


@pytest.fixture(scope="package")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    return write_trials(tmp_path_factory.mktemp("raw"), 4)


@pytest.fixture(scope="package")
def calibration(recordings: list[Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    return truth_calibration(recordings[0], tmp_path_factory.mktemp("cal") / "calib.json")
