"""CLI fixtures: a small dataset of two robot trials and one simulated sequence."""

from __future__ import annotations

from pathlib import Path

import pytest

import uwlpd
from uwlpd.meta.dataset import DatasetInfo

from ..conftest import make_robot, make_sim


@pytest.fixture
def ds(tmp_path: Path, info: DatasetInfo) -> Path:
    """``c.zarr``: r0 (mug, fill 60, minimal motion), r1 (cup, fill 90) and s0 (sim)."""
    path = tmp_path / "c.zarr"
    with uwlpd.create_dataset(path, info) as w:
        w.add_trial(*make_robot("r0", source="mug", fill=60, motion="minimal"))
        w.add_trial(*make_robot("r1", seed=1, source="cup", fill=90))
        w.add_trial(*make_sim("s0"))
    return path
