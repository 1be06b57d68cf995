"""``validate`` finds what is wrong and names it; a good dataset validates."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import zarr

from uwlpd.errors import FormatVersionError, NotADatasetError
from uwlpd.store.validate import validate_dataset


@pytest.fixture
def good(three_trials: Path) -> Path:
    return three_trials


def test_good_dataset_validates(good: Path) -> None:
    report = validate_dataset(str(good))
    assert report.ok and report.problems == [] and report.trials == 3


def test_problems_are_listed_and_named(good: Path) -> None:
    root = zarr.open_group(good, mode="r+")
    depth_json = good / "trials" / "r1" / "depth" / "zarr.json"
    committed_bytes = depth_json.stat().st_size
    del root["trials/r0/labels/valid"]
    root["trials/r1"].attrs["calibration_id"] = "missing-cal"
    root["trials/r1/depth"].attrs["units"] = "m"
    report = validate_dataset(str(good))
    assert not report.ok
    text = "\n".join(report.problems)
    trials = good / "trials"
    assert f"{trials}/r0/labels/valid/zarr.json: missing; trials/r0 was committed with it" in text
    assert f"{trials}/r0/labels/valid/c/0/0/0: missing; trials/r0 was committed with it" in text
    assert "trial 'r0': array(s) 'labels/valid' were committed but are missing" in text
    assert f"{trials}/r1/zarr.json: the metadata of trial 'r1' differs from what was committed" in text
    assert committed_bytes - depth_json.stat().st_size == 1  # "mm" -> "m"
    assert (f"{trials}/r1/depth/zarr.json: {depth_json.stat().st_size} bytes, but trials/r1 was committed with "
            f"{committed_bytes} bytes") in text
    assert "trial 'r1': calibration_id 'missing-cal' is not in the dataset" in text
    assert "trial 'r1': array 'depth' attribute units is 'm', expected 'mm'" in text
    assert ("catalog/zarr.json: the catalog row of trial 'r1' differs from the trial's metadata in "
            "calibration_id") in text
    assert not any("'s0'" in p for p in report.problems)


def test_bad_metadata_is_a_problem(good: Path) -> None:
    zarr.open_group(good, mode="r+")["trials/s0"].attrs["variables"] = {"source": "teapot"}
    report = validate_dataset(str(good))
    assert any("s0" in p and "teapot" in p for p in report.problems)


def test_leftover_partial_is_a_warning(good: Path) -> None:
    zarr.open_group(good / "trials" / ".partial-r9-0123", mode="w", attributes={"complete": False})
    report = validate_dataset(str(good))
    assert report.ok and any(".partial-r9-0123" in w for w in report.warnings)


def test_opening_errors_raise(good: Path, tmp_path: Path) -> None:
    zarr.open_group(good, mode="r+").attrs["uwlpd_format"] = "3.0"
    with pytest.raises(FormatVersionError):
        validate_dataset(str(good))
    foreign = tmp_path / "plain.zarr"
    zarr.open_group(foreign, mode="w").create_array("x", shape=(2,), dtype=np.int8)
    with pytest.raises(NotADatasetError):
        validate_dataset(str(foreign))
