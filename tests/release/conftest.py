"""Release fixtures: small generated datasets and built releases (the S3 server is in tests/conftest.py)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import uwlpd
from uwlpd.progress import Progress, ProgressEvent
from uwlpd.release import build_release

from ..conftest import make_robot, make_sim

PROVENANCE = {"uwlpd_version": "0.1.0", "created": "2026-01-01T00:00:00Z",
              "groundtruth": {"threshold": 0.6, "onset_c": 35.0},
              "steps": ["register", "normalize", "threshold"]}


def robot(trial_id: str, seed: int, **variables: Any) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """A robot trial (meta as a dict with fixed provenance, arrays)."""
    meta, arrays = make_robot(trial_id, seed=seed, frames=6, **variables)
    data = meta.model_dump(mode="json")
    data["provenance"] = PROVENANCE
    return data, arrays


def write_dataset(path: Path, trials: list[tuple[dict[str, Any], dict[str, np.ndarray]]]) -> Path:
    """A new dataset at ``path`` holding ``trials``."""
    info = {"name": "uwlpd-test", "version": "0.0.1", "citation": "Schenck & Fox 2017",
            "created": "2026-01-01T00:00:00Z"}
    with uwlpd.create_dataset(path, info) as writer:
        for meta, arrays in trials:
            writer.add_trial(meta, arrays)
    return path


@pytest.fixture
def base_trials() -> list[tuple[dict[str, Any], dict[str, np.ndarray]]]:
    """Three robot trials (one of the test collection) and one simulated sequence."""
    trials = [robot("r0", 0, collection="test"), robot("r1", 1, collection="new", motion="high"),
              robot("r2", 2, collection="new")]
    sim_meta, sim_arrays = make_sim("s0", seed=3)
    return [*trials, (sim_meta.model_dump(mode="json"), sim_arrays)]


SPLITS = {"test": 'collection == "test"', "train": 'domain == "robot" and collection != "test"'}


@pytest.fixture
def dataset(tmp_path: Path, base_trials: list[tuple[dict[str, Any], dict[str, np.ndarray]]]) -> Path:
    """A small Zarr dataset."""
    return write_dataset(tmp_path / "ds.zarr", base_trials)


@pytest.fixture
def release(tmp_path: Path, dataset: Path) -> Path:
    """Release 1.0.0 of :func:`dataset` with a train and a test split."""
    out = tmp_path / "v1.0.0"
    build_release(dataset, out, "1.0.0", splits=SPLITS)
    return out


@pytest.fixture
def fail_after() -> Callable[[int], Progress]:
    """``fail_after(n)``: a progress callback that raises once ``n`` files are uploaded (``"upload"`` events)."""
    def make(count: int) -> Progress:
        uploaded: list[str] = []

        def hook(event: ProgressEvent) -> None:
            if event.task == "upload" and event.item is not None:
                uploaded.append(event.item)
            if len(uploaded) >= count:
                raise ConnectionError(f"injected failure after {len(uploaded)} files")
        return hook
    return make
