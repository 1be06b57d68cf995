"""Small generated datasets for loader tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import uwlpd
from uwlpd.store.examples import robot_arrays, robot_meta, sim_arrays, sim_meta

SIZE = (64, 48)
"""(width, height) the tests load at: the generated frames' own size, so nothing is resized."""


def make_dataset(path: Path, robot: int = 2, sim: int = 1, frames: int = 6) -> Path:
    rng = np.random.default_rng(0)
    with uwlpd.create_dataset(path, {"name": "loaders"}) as w:
        for i in range(robot):
            target = "gold_mug" if i == 0 else "bowl"
            w.add_trial(robot_meta(f"r{i}", rng, target=target), robot_arrays(frames, 48, 64, seed=i))
        for i in range(sim):
            w.add_trial(sim_meta(f"s{i}", rng), sim_arrays(frames, 48, 64, seed=10 + i))
    return path


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two robot trials (r0 target gold_mug, r1 bowl) and one sim trial, 6 frames of 48x64."""
    return make_dataset(tmp_path_factory.mktemp("loaders") / "ds.zarr")
