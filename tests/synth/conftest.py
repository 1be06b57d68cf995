"""Tiny synthetic recordings shared by the synth tests (made once per session in a temp dir)."""

from __future__ import annotations

from pathlib import Path

import pytest

from uwlpd.meta import RobotVariables
from uwlpd.synth import Phenomena, RobotTrialParams, write_robot_trial

TINY_SCALE = 0.25
TINY_FRAMES = 14


def tiny_params(**changes: object) -> RobotTrialParams:
    """A 14-frame 160x120 trial pouring from frame ~1 on (late onset off) unless changed."""
    variables = changes.pop("variables", None) or RobotVariables(
        arm="right",
        source="cup",
        target="bowl",
        fill=90,
        trajectory="dump",
        motion="minimal",
        collection="new",
    )
    fields: dict[str, object] = {
        "trial_id": "tiny",
        "variables": variables,
        "frames": TINY_FRAMES,
        "scale": TINY_SCALE,
        "phenomena": Phenomena(late_onset=False, noise=True),
        "seed": 3,
    }
    fields.update(changes)
    return RobotTrialParams.model_validate(fields)


@pytest.fixture(scope="session")
def tiny_recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The same tiny trial in every format: format → trial directory."""
    root = tmp_path_factory.mktemp("synth-formats")
    return {fmt: write_robot_trial(root / fmt, tiny_params(), fmt) for fmt in ("mcap", "mcap-ros1", "ros1", "folder")}
