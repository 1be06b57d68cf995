"""Zarr on an fsspec URL (the in-memory file system): object-store visibility rules."""

from __future__ import annotations

import uuid
from collections.abc import Iterator

import fsspec
import numpy as np
import pytest
import zarr

import uwlpd
from uwlpd.errors import WriteError

from ..conftest import make_robot
from .test_conformance import FailingArray


@pytest.fixture
def url() -> Iterator[str]:
    url = f"memory://bucket-{uuid.uuid4().hex[:8]}/ds.zarr"
    yield url
    fs, path = fsspec.core.url_to_fs(url)
    if fs.exists(path):
        fs.rm(path, recursive=True)


def listing(url: str) -> dict[str, bytes]:
    fs, path = fsspec.core.url_to_fs(url)
    return {p: fs.cat_file(p) for p in fs.find(path)}


def test_round_trip_over_url(url: str) -> None:
    meta, arrays = make_robot("r0", frames=40)
    with uwlpd.create_dataset(url, {"name": "remote"}) as w:
        w.add_trial(meta, arrays)
    with uwlpd.open_dataset(url) as ds:
        assert ds.format == "zarr" and ds.trial_ids == ["r0"]
        np.testing.assert_array_equal(ds.trials["r0"].color[33:36], arrays["color"][33:36])
        assert ds.query("fill >= 0") == ["r0"]


def test_incomplete_trial_is_skipped(url: str) -> None:
    with uwlpd.create_dataset(url, {"name": "remote"}) as w:
        w.add_trial(*make_robot("r0"))
        w.add_trial(*make_robot("r1", seed=1))
    zarr.open_group(url, mode="r+")["trials/r1"].attrs["complete"] = False
    with uwlpd.open_dataset(url) as ds:
        assert ds.trial_ids == ["r0"] and "r1" not in ds.trials
        assert ds.query("fill >= 0") == ["r0"]


def test_failed_write_leaves_store_as_it_was(url: str) -> None:
    with uwlpd.create_dataset(url, {"name": "remote"}) as w:
        w.add_trial(*make_robot("r0"))
    before = listing(url)
    meta, arrays = make_robot("r1", frames=70)
    arrays["thermal"] = FailingArray(arrays["thermal"], ok_blocks=1)  # type: ignore[assignment]
    with pytest.raises(WriteError), uwlpd.DatasetWriter.open(url) as ds:
        ds.add_trial(meta, arrays)
    assert listing(url) == before
