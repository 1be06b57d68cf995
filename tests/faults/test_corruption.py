"""Corruption matrix: delete, truncate or replace each kind of file of a small dataset.

Every case: ``uwlpd validate`` exits 1 naming the damaged file (no traceback), and reading what
the file holds raises :class:`CorruptDataError` instead of returning fill values.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

import uwlpd
from uwlpd.cli.main import cli
from uwlpd.errors import CorruptDataError
from uwlpd.store.validate import validate_dataset

from .store_helpers import make_dataset

# file (relative to the dataset) -> what reading it means
READS: dict[str, Callable[[uwlpd.Dataset], object]] = {
    "trials/t00/color/c/1/0/0/0": lambda ds: ds.trials["t00"].color[35],          # a shard (frames 32-39)
    "trials/t00/labels/liquid/c/0/0/0": lambda ds: ds.trials["t00"].labels.liquid[3],
    "trials/t00/time_ns/c/0": lambda ds: ds.trials["t00"].time_ns[:],             # the one chunk of time_ns
    "trials/t00/depth/zarr.json": lambda ds: ds.trials["t00"].depth[0],           # an array's metadata
    "trials/t00/labels/zarr.json": lambda ds: ds.trials["t00"].labels.liquid[0],  # a subgroup's metadata
}
READ_OK = {  # damage that validate reports but reads do not need to see: the data read is intact
    ("trials/t00/labels/zarr.json", "replace"), ("trials/t00/labels/zarr.json", "delete"),
    ("trials/t00/depth/zarr.json", "replace"),  # thermal's metadata: blosc reads depth's own chunks right
}
READS |= {
    "trials/t00/zarr.json": lambda ds: ds.trials["t00"].color[0],                 # the trial's metadata
    "calibrations/cal/points_color/c/0/0": lambda ds: ds.calibrations["cal"].points_color,
}


REPLACEMENTS = {  # a valid file of the same kind, but another one
    "trials/t00/color/c/1/0/0/0": "trials/t00/color/c/0/0/0/0",           # the same size, other frames
    "trials/t00/labels/liquid/c/0/0/0": "trials/t00/labels/valid/c/0/0/0",
    "trials/t00/time_ns/c/0": "trials/t00/depth/c/0/0/0",
    "trials/t00/depth/zarr.json": "trials/t00/thermal/zarr.json",
    "trials/t00/labels/zarr.json": "catalog/zarr.json",
    "trials/t00/zarr.json": "trials/t01/zarr.json",
    "calibrations/cal/points_color/c/0/0": "calibrations/cal/points_thermal/c/0/0",
}


def _replacement(dataset: Path, rel: str) -> Path:
    return dataset / REPLACEMENTS[rel]


def damage(dataset: Path, rel: str, how: str) -> None:
    path = dataset / rel
    if how == "delete":
        path.unlink()
    elif how == "truncate":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    else:
        other = _replacement(dataset, rel)
        assert other.read_bytes() != path.read_bytes()
        shutil.copyfile(other, path)


@pytest.fixture
def small(tmp_path: Path) -> Path:
    path = tmp_path / "ds.zarr"
    make_dataset(path, 2)
    with uwlpd.DatasetWriter.open(path) as ds:
        for cid, seed in (("cal", 0), ("cal2", 1)):
            points = np.random.default_rng(seed).random((6, 2)).astype(np.float32) * 10
            ds.add_calibration({"calibration_id": cid, "affine": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], "rmse_px": 0.1,
                                "color_size": [16, 12], "thermal_size": [16, 12]},
                               points, points + 1)
    assert validate_dataset(str(path)).ok
    return path


@pytest.mark.parametrize("how", ["delete", "truncate", "replace"])
@pytest.mark.parametrize("rel", sorted(READS))
def test_damaged_file_is_named_and_never_read_as_fill(small: Path, rel: str, how: str) -> None:
    damage(small, rel, how)
    result = CliRunner().invoke(cli, ["validate", str(small)])
    assert result.exit_code == 1, result.output
    assert ("Traceback" not in result.output and result.exception is None) or isinstance(result.exception, SystemExit)
    shown = rel if rel != "trials/t00/zarr.json" or how != "replace" else "trials/t00"
    assert shown in result.stderr, result.stderr
    if (rel, how) in READ_OK:
        with uwlpd.open_dataset(small) as ds:
            assert np.asarray(READS[rel](ds)).size > 0
    else:
        with uwlpd.open_dataset(small) as ds, pytest.raises(CorruptDataError):
            READS[rel](ds)
    with uwlpd.open_dataset(small) as ds:  # the other trial is untouched
        np.testing.assert_array_equal(ds.trials["t01"].color[35].shape, (12, 16, 3))


def _flip_fill(catalog_json: Path) -> None:
    """Change one trial's ``fill`` in the catalog, keeping the JSON valid (a one-bit flip: 30 -> 10...)."""
    meta = json.loads(catalog_json.read_text())
    row = meta["attributes"]["rows"][0]
    row["fill"] = row["fill"] ^ 0b100 if row["fill"] else 4
    catalog_json.write_text(json.dumps(meta))


@pytest.mark.parametrize("how", ["flip", "delete", "truncate", "replace"])
def test_damaged_catalog_fails_validate_and_queries_stay_right(small: Path, tmp_path: Path, how: str) -> None:
    with uwlpd.open_dataset(small) as ds:
        fill = ds.trial_meta("t00").variables.fill
        expected = ds.query(f"fill == {fill}")
    catalog = small / "catalog" / "zarr.json"
    if how == "flip":
        _flip_fill(catalog)
    elif how == "replace":
        other = tmp_path / "other.zarr"
        make_dataset(other, 3, frames=3)  # t00, t01 and a t02 this dataset does not hold
        shutil.copyfile(other / "catalog" / "zarr.json", catalog)
    else:
        damage(small, "catalog/zarr.json", how)
    report = validate_dataset(str(small))
    assert not report.ok and any("catalog" in p for p in report.problems), report
    result = CliRunner().invoke(cli, ["validate", str(small)])
    assert result.exit_code == 1 and "catalog" in result.stderr and "Traceback" not in result.output
    with uwlpd.open_dataset(small) as ds:
        assert ds.query(f"fill == {fill}") == expected  # derived from the trials, not the damaged catalog


def test_trial_without_metadata_is_reported(small: Path) -> None:
    (small / "trials" / "t01" / "zarr.json").unlink()
    report = validate_dataset(str(small))
    assert any("trials/t01: holds data but no metadata" in p for p in report.problems), report.problems
    with uwlpd.open_dataset(small) as ds:
        assert ds.trial_ids == ["t00"]
        with pytest.raises(CorruptDataError, match="t01"):
            ds.trials["t01"]


def test_without_records_validate_notes_it_and_deep_reads_every_chunk(small: Path) -> None:
    for group in ("trials/t00", "trials/t01", "calibrations/cal", "calibrations/cal2"):
        meta_path = small / group / "zarr.json"
        meta = json.loads(meta_path.read_text())
        del meta["attributes"]["uwlpd_commit"]  # as written before format 1.3
        meta_path.write_text(json.dumps(meta))
    report = validate_dataset(str(small))
    assert report.ok and any("4 trial(s) or calibration(s) have no commit record" in w for w in report.warnings)
    shard = small / "trials" / "t00" / "depth" / "c" / "0" / "0" / "0"
    data = bytearray(shard.read_bytes())
    data[20] ^= 0x01  # inside the first chunk
    shard.write_bytes(bytes(data))
    assert validate_dataset(str(small)).ok  # nothing to check the file against
    deep = validate_dataset(str(small), deep=True)
    assert not deep.ok and any(str(shard) in p for p in deep.problems), deep.problems


def test_hdf5_bad_json_attribute_and_damaged_chunk(small: Path, tmp_path: Path) -> None:
    h5 = tmp_path / "ds.h5"
    uwlpd.store.convert.convert_dataset(small, h5)
    with h5py.File(h5, "r+") as f:
        f["trials/t00"].attrs["variables"] = "{not json"
    result = CliRunner().invoke(cli, ["validate", str(h5)])
    assert result.exit_code == 1 and "attribute 'variables' of /trials/t00" in result.stderr
    assert str(h5) in result.stderr and "Traceback" not in result.output
    with uwlpd.open_dataset(h5) as ds, pytest.raises(CorruptDataError, match="variables"):
        ds.trials["t00"]
    with h5py.File(h5, "r+") as f:
        offset = f["trials/t01/depth"].id.get_chunk_info(0).byte_offset
    with open(h5, "r+b") as fh:
        fh.seek(offset + 8)
        byte = fh.read(1)
        fh.seek(offset + 8)
        fh.write(bytes([byte[0] ^ 0xFF]))
    deep = validate_dataset(str(h5), deep=True)
    assert any("trial 't01': array 'depth'" in p for p in deep.problems), deep.problems
    with uwlpd.open_dataset(h5) as ds, pytest.raises(CorruptDataError):
        ds.trials["t01"].depth[0]
