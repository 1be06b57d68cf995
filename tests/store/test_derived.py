"""``DatasetWriter.add_derived``: a derived array added to a committed trial, atomically, on every backend."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import uwlpd
from uwlpd.errors import LayoutError, TrialNotFoundError, WriteError
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.store import layout
from uwlpd.store.leftovers import find_leftovers
from uwlpd.store.validate import validate_dataset

from ..conftest import make_robot, tree_digest
from .test_conformance import FailingArray

FRAMES = 70  # two shards of SHARD_FRAMES (64): a failure can come after the first


@pytest.fixture(params=[".zarr", ".h5"])
def dataset(request: pytest.FixtureRequest, tmp_path: Path, info: DatasetInfo) -> Path:
    path = tmp_path / f"ds{request.param}"
    with uwlpd.create_dataset(path, info) as writer:
        writer.add_trial(*make_robot("r0", seed=0, frames=FRAMES))
        writer.add_trial(*make_robot("r1", seed=1, frames=5))
    return path


def _derived(seed: int, frames: int = FRAMES, width: int = 3) -> np.ndarray:
    return np.random.default_rng(seed).random((frames, 4, width)).astype(np.float32)


def _arrays(path: Path, trial_id: str) -> dict[str, np.ndarray]:
    with uwlpd.open_dataset(path) as ds:
        return {name: np.asarray(a) for name, a in ds.trial(trial_id).arrays.items()}


def _record(path: Path) -> Any:
    with uwlpd.open_dataset(path) as ds:
        return ds.backend.commit_record(layout.trial_path("r0"))


def test_adds_the_array_and_validates(dataset: Path) -> None:
    before = _arrays(dataset, "r0")
    flow = _derived(0)
    with uwlpd.DatasetWriter.open(dataset) as writer:
        writer.add_derived("r0", "cache/test", flow, attrs={"units": "px"})
    after = _arrays(dataset, "r0")
    np.testing.assert_array_equal(after.pop("cache/test"), flow)
    assert after.keys() == before.keys()
    for name in before:
        np.testing.assert_array_equal(after[name], before[name], err_msg=name)
    with uwlpd.open_dataset(dataset) as ds:
        assert ds.trial("r0")["cache/test"].attrs["units"] == "px"
        assert "cache/test" in ds.backend.commit_record(layout.trial_path("r0"))["arrays"]  # type: ignore[index]
        assert ds.catalog_is_current() and "cache/test" not in ds.trial("r1").arrays
    report = validate_dataset(str(dataset), deep=True)
    assert report.ok, report.problems
    assert not find_leftovers(str(dataset))


def test_readding_replaces_it(dataset: Path) -> None:
    with uwlpd.DatasetWriter.open(dataset) as writer:
        writer.add_derived("r0", "cache/test", _derived(0))
        writer.add_derived("r0", "cache/test", _derived(1, width=5))
    with uwlpd.open_dataset(dataset) as ds:
        np.testing.assert_array_equal(ds.trial("r0")["cache/test"][:], _derived(1, width=5))
    assert validate_dataset(str(dataset)).ok
    assert not find_leftovers(str(dataset))


def test_a_failure_midway_leaves_the_trial_unchanged(dataset: Path) -> None:
    with uwlpd.DatasetWriter.open(dataset) as writer:
        writer.add_derived("r0", "cache/test", _derived(0))
    before, arrays, record = tree_digest(dataset), _arrays(dataset, "r0"), _record(dataset)
    with uwlpd.DatasetWriter.open(dataset) as writer:
        with pytest.raises(WriteError, match=r"cache/test.*r0.*disk on fire"):
            writer.add_derived("r0", "cache/test", FailingArray(_derived(1), ok_blocks=1))
        with pytest.raises(WriteError):
            writer.add_derived("r0", "cache/other", FailingArray(_derived(2), ok_blocks=1))
    if dataset.suffix == ".zarr":  # an HDF5 session rewrites its file: compare what it holds
        assert tree_digest(dataset) == before
    assert _record(dataset) == record
    after = _arrays(dataset, "r0")
    assert after.keys() == arrays.keys()
    for name in arrays:
        np.testing.assert_array_equal(after[name], arrays[name], err_msg=name)
    assert validate_dataset(str(dataset)).ok


_KILLED = textwrap.dedent("""
    import os, signal, sys
    import numpy as np
    import uwlpd

    class Dies:
        shape, dtype = (70, 4, 3), np.dtype(np.float32)

        def __getitem__(self, key):
            if key.start:  # the second shard: the first is written
                os.kill(os.getpid(), signal.SIGKILL)
            return np.ones((key.stop - key.start, 4, 3), np.float32)

    writer = uwlpd.DatasetWriter.open(sys.argv[1])
    writer.add_derived("r0", "cache/test", Dies())
""")


def test_a_killed_add_derived_leaves_the_trial_as_it_was(dataset: Path) -> None:
    before = _arrays(dataset, "r0")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    run = subprocess.run([sys.executable, "-c", _KILLED, str(dataset)], env=env, capture_output=True, timeout=120)
    assert run.returncode == -signal.SIGKILL, run.stderr.decode()
    after = _arrays(dataset, "r0")
    assert after.keys() == before.keys()
    for name in before:
        np.testing.assert_array_equal(after[name], before[name], err_msg=name)
    with uwlpd.DatasetWriter.open(dataset) as writer:  # the next writer removes the staging
        assert writer.trial_ids() == ["r0", "r1"]
    assert not find_leftovers(str(dataset))
    assert validate_dataset(str(dataset)).ok


def test_refused_names_shapes_and_trials(dataset: Path) -> None:
    before = tree_digest(dataset)
    with uwlpd.DatasetWriter.open(dataset) as writer:
        with pytest.raises(LayoutError, match="cache/<name>"):
            writer.add_derived("r0", "labels/liquid", _derived(0))
        with pytest.raises(LayoutError, match=r"one row per frame \(70\)"):
            writer.add_derived("r0", "cache/test", _derived(0, frames=5))
        with pytest.raises(TrialNotFoundError, match="r9"):
            writer.add_derived("r9", "cache/test", _derived(0))
    assert tree_digest(dataset) == before


def test_a_replace_killed_between_its_renames_is_undone_by_the_next_writer(tmp_path: Path, info: DatasetInfo) -> None:
    path = tmp_path / "ds.zarr"
    with uwlpd.create_dataset(path, info) as writer:
        writer.add_trial(*make_robot("r0", seed=0, frames=FRAMES))
    before = _arrays(path, "r0")
    (path / "trials" / "r0").rename(path / "trials" / ".trash-r0-0123abcd")  # the old trial moved aside, no new one
    with uwlpd.DatasetWriter.open(path) as writer:
        assert writer.trial_ids() == ["r0"]
    after = _arrays(path, "r0")
    for name in before:
        np.testing.assert_array_equal(after[name], before[name], err_msg=name)
    assert not find_leftovers(str(path)) and validate_dataset(str(path)).ok
