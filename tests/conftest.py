"""Shared fixtures: generated trials and datasets in tmp_path, the shared real data folder."""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from uwlpd.meta.dataset import DatasetInfo
from uwlpd.store.examples import robot_arrays, robot_meta, sim_arrays, sim_meta

SHARED_DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"

BACKENDS = {"zarr": "ds.zarr", "hdf5": "ds.h5"}


@pytest.fixture
def shared_data() -> Path:
    """``../shared/data``; tests using it skip cleanly where it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real outside data not found at {SHARED_DATA}")
    return SHARED_DATA.resolve()


@pytest.fixture(params=sorted(BACKENDS))
def backend_name(request: pytest.FixtureRequest) -> str:
    """Each storage backend in turn."""
    return str(request.param)


@pytest.fixture
def dataset_path(tmp_path: Path, backend_name: str) -> Path:
    """Where a dataset of the current backend goes."""
    return tmp_path / BACKENDS[backend_name]


@pytest.fixture
def info() -> DatasetInfo:
    return DatasetInfo(name="test", version="1.2.3", citation="Schenck & Fox 2017")


def make_robot(trial_id: str, seed: int = 0, frames: int = 5, **variables: Any) -> tuple[Any, dict[str, np.ndarray]]:
    """A robot TrialMeta and its arrays (small: 12x16 color, 12x16 thermal)."""
    rng = np.random.default_rng(seed)
    return robot_meta(trial_id, rng, **variables), robot_arrays(frames, 12, 16, seed=seed)


def make_sim(trial_id: str, seed: int = 0, frames: int = 4) -> tuple[Any, dict[str, np.ndarray]]:
    """A sim TrialMeta and its arrays (small)."""
    rng = np.random.default_rng(seed)
    return sim_meta(trial_id, rng), sim_arrays(frames, 12, 16, seed=seed)


@pytest.fixture
def robot_trial() -> Callable[..., tuple[Any, dict[str, np.ndarray]]]:
    """Factory: ``robot_trial(trial_id, seed=0, frames=5, **variables)``."""
    return make_robot


@pytest.fixture
def sim_trial() -> Callable[..., tuple[Any, dict[str, np.ndarray]]]:
    """Factory: ``sim_trial(trial_id, seed=0, frames=4)``."""
    return make_sim


def tree_digest(path: Path) -> dict[str, str]:
    """sha256 of every file under ``path`` (or of ``path`` itself if it is a file)."""
    if path.is_file():
        return {path.name: hashlib.sha256(path.read_bytes()).hexdigest()}
    out = {}
    for root, _dirs, files in os.walk(path):
        for name in files:
            full = Path(root) / name
            out[str(full.relative_to(path))] = hashlib.sha256(full.read_bytes()).hexdigest()
    return out


@pytest.fixture
def digest() -> Callable[[Path], dict[str, str]]:
    return tree_digest
