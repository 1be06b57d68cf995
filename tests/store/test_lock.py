"""The dataset lock: shared within a process, joined by token, leftovers removed on taking it."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import zarr

from uwlpd.errors import DatasetLockedError
from uwlpd.store import layout
from uwlpd.store.lock import acquire_lock, holder
from uwlpd.store.validate import validate_dataset

from ..conftest import make_robot


def test_shared_in_process_and_removed_when_released(tmp_path: Path) -> None:
    url = str(tmp_path / "ds.zarr")
    with acquire_lock(url) as outer:
        assert outer.fresh and Path(layout.lock_path(url)).exists()
        info = holder(url)
        assert info is not None and info["pid"] == os.getpid() and info["token"] == outer.token
        with acquire_lock(url) as inner:
            assert not inner.fresh and inner.token == outer.token
        assert Path(layout.lock_path(url)).exists()  # the outer share still holds it
        with pytest.raises(DatasetLockedError, match="no longer holds"):
            acquire_lock(str(tmp_path / "other.zarr"), token=outer.token)
    assert not Path(layout.lock_path(url)).exists() and holder(url) is None


def test_leftovers_are_reported_then_removed_by_the_next_writer(tmp_path: Path, info: object) -> None:
    import uwlpd

    path = tmp_path / "ds.zarr"
    with uwlpd.create_dataset(path, info) as w:  # type: ignore[arg-type]
        w.add_trial(*make_robot("r0"))
    made = [path / "trials" / ".partial-r9-0123", path / "calibrations" / ".partial-c-1",
            tmp_path / ".ds.zarr.partial-abc", tmp_path / ".ds.zarr.stage-abc"]
    for group in made:
        zarr.open_group(group, mode="w")
    temp = path / "trials" / f"zarr.{'a' * 32}.partial"
    temp.write_text("{}")
    report = validate_dataset(str(path))
    assert report.ok
    for left in [*made, temp]:
        assert any(str(left) in w for w in report.warnings), (left, report.warnings)
    with acquire_lock(str(path)) as lock:
        assert sorted(lock.removed) == sorted(str(p) for p in [*made, temp])
    assert not any(p.exists() for p in [*made, temp])
    assert sorted(os.listdir(tmp_path)) == ["ds.zarr"]
