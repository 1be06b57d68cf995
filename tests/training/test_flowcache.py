"""``uwlpd precompute flow`` writes cache/flow; the loaders use it when it fits the working size."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import uwlpd
from uwlpd.cli.main import cli
from uwlpd.errors import LoaderError
from uwlpd.loaders import FrameDataset
from uwlpd.loaders.flowcache import FLOW_CACHE, precompute_flow
from uwlpd.progress import ProgressEvent

from ..loaders.conftest import SIZE, make_dataset
from ..progress_checks import completed_task


@pytest.fixture
def cached(dataset: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "cached.zarr"
    shutil.copytree(dataset, copy)
    result = CliRunner().invoke(cli, ["precompute", "flow", str(copy), "--size", "64x48",
                                      "--query", 'domain == "robot"'])
    assert result.exit_code == 0 and "written for 2 trial(s)" in result.stdout, result.output
    return copy


def test_cached_flow_matches_flow_computed_on_the_fly(dataset: Path, cached: Path) -> None:
    trial, original = uwlpd.open_dataset(cached).trial("r1"), uwlpd.open_dataset(dataset).trial("r1")
    flow = trial[FLOW_CACHE]
    assert flow.dtype == np.float16 and flow.shape == (6, 48, 64, 3)
    assert flow.attrs["size"] == [64, 48] and flow.attrs["channels"] == ["sin", "cos", "magnitude"]
    assert np.array_equal(trial.color[:], original.color[:]) and trial.meta == original.meta
    from_cache = FrameDataset(cached, ["r1"], inputs="flow", size=SIZE, flow_cache="require")
    computed = FrameDataset(cached, ["r1"], inputs="flow", size=SIZE, flow_cache="ignore")
    for i in (0, 3, 5):
        a, b = from_cache[i]["input"].numpy(), computed[i]["input"].numpy()
        np.testing.assert_allclose(a, b, atol=2e-3, rtol=2e-3)


def test_a_cache_of_another_size_is_not_used(cached: Path) -> None:
    with pytest.raises(LoaderError, match="precompute flow"):
        FrameDataset(cached, ["r1"], inputs="gray+flow", size=(32, 24), flow_cache="require")[0]
    assert FrameDataset(cached, ["r1"], inputs="gray+flow", size=(32, 24))[0]["input"].shape == (4, 24, 32)
    with pytest.raises(LoaderError, match="no cache/flow"):
        FrameDataset(cached, ["s0"], inputs="flow", size=SIZE, flow_cache="require")[0]


def test_precompute_skips_current_trials_and_keeps_everything_else(cached: Path) -> None:
    before = uwlpd.open_dataset(cached).trial("r0")
    events: list[ProgressEvent] = []
    assert precompute_flow(cached, size=SIZE, progress=events.append) == ["s0"]
    done = completed_task(events, "flow", 3, "trial")
    assert [(e.item, e.info["written"]) for e in done[1:]] == [("r0", False), ("r1", False), ("s0", True)]
    after = uwlpd.open_dataset(cached).trial("r0")
    assert set(after.arrays) == set(before.arrays)
    assert after.thermal.attrs["scale_factor"] == before.thermal.attrs["scale_factor"]
    assert precompute_flow(cached, ["r0"], size=SIZE, overwrite=True) == ["r0"]


def test_precompute_works_on_hdf5(tmp_path: Path) -> None:
    path = make_dataset(tmp_path / "ds.h5", robot=1, sim=0, frames=3)
    assert precompute_flow(path, size=SIZE) == ["r0"]
    trial = uwlpd.open_dataset(path).trial("r0")
    assert trial[FLOW_CACHE].shape == (3, 48, 64, 3) and trial.depth.shape == (3, 48, 64)
