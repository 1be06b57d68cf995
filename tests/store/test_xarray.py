"""xarray reads datasets natively: open_datatree on Zarr, h5netcdf on HDF5, Trial.to_xarray."""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest

import uwlpd
from uwlpd.errors import MissingDependencyError
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.store import layout
from uwlpd.store.convert import convert_dataset
from uwlpd.store.validate import validate_dataset

xr = pytest.importorskip("xarray")
pytest.importorskip("h5netcdf")

from uwlpd.demo import run_demo  # noqa: E402

from ..conftest import make_robot  # noqa: E402

COLOR_DIMS = {"frame", "y", "x", "channel"}


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("demo")
    return Path(run_demo(str(out), trials=2, frames=6, scale=0.25, workers=1).dataset)


@pytest.fixture(scope="module")
def demo_h5(demo: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("h5") / "demo.h5"
    convert_dataset(demo, path)
    return path


def expected_celsius(counts: np.ndarray) -> np.ndarray:
    return counts.astype(np.float64) * 0.01 - 273.15  # the demo's centikelvin radiometry


def check_trial_node(node: object, trial: uwlpd.Trial) -> None:
    ds = node  # an xarray Dataset (or DatasetView)
    assert ds["thermal"].dims == ("frame", "thermal_y", "thermal_x")  # type: ignore[index]
    assert ds["color"].dims == ("frame", "y", "x", "channel")  # type: ignore[index]
    assert ds["depth"].dims == ("frame", "y", "x")  # type: ignore[index]
    np.testing.assert_allclose(ds["thermal"].values, expected_celsius(trial.thermal[:]), rtol=0, atol=1e-9)  # type: ignore[index]
    assert ds["thermal"].attrs["units"] == "degC" and "scale_factor" not in ds["thermal"].attrs  # type: ignore[index]
    time = ds["time_ns"]  # type: ignore[index]
    assert time.dtype == np.dtype("datetime64[ns]") and "time_ns" in ds.coords  # type: ignore[attr-defined]
    np.testing.assert_array_equal(time.values.astype(np.int64), trial.time_ns[:])  # exact to the ns
    np.testing.assert_array_equal(ds["color"].values, trial.color[:])  # type: ignore[index]
    np.testing.assert_array_equal(ds["depth"].values, trial.depth[:])  # type: ignore[index]


def test_open_datatree_opens_every_group_with_named_dimensions(demo: Path) -> None:
    dataset = uwlpd.open_dataset(demo)
    tree = xr.open_datatree(demo, engine="zarr", consolidated=False)
    paths = {node.path for node in tree.subtree}
    trial_ids = dataset.trial_ids
    assert len(trial_ids) == 2
    expected = {"/", "/trials", "/calibrations", "/catalog", *(f"/calibrations/{c}" for c in dataset.calibration_ids)}
    for tid in trial_ids:
        expected |= {f"/trials/{tid}", f"/trials/{tid}/labels", f"/trials/{tid}/cache"}
    assert paths == expected
    for node in tree.subtree:
        for name in node.dataset.dims:
            assert not str(name).startswith(("dim_", "phony_dim")) and not str(name).isdigit(), (node.path, name)
    for tid in trial_ids:
        trial = dataset.trial(tid)
        check_trial_node(tree[f"trials/{tid}"].dataset, trial)
        labels = tree[f"trials/{tid}/labels"].dataset
        assert labels["liquid"].dims == ("frame", "y", "x")
        np.testing.assert_array_equal(labels["valid"].values, trial.labels.valid[:])
        assert labels["liquid"].attrs["flag_meanings"] == "no_liquid liquid"
        index = tree[f"trials/{tid}/cache"].dataset["frame_index"]
        assert index.dims == ("frame", "frame_index_column") and index.shape == (len(trial), 8)
    cal = dataset.calibration(dataset.calibration_ids[0])
    cal_node = tree[f"calibrations/{dataset.calibration_ids[0]}"].dataset
    assert cal_node["points_thermal"].dims == ("point", "xy")
    np.testing.assert_array_equal(cal_node["points_color"].values, cal.points_color)
    assert json.loads(json.dumps(tree["catalog"].attrs["rows"]))[0]["trial_id"] in trial_ids


def test_a_trial_from_hdf5_opens_through_h5netcdf(demo: Path, demo_h5: Path) -> None:
    dataset = uwlpd.open_dataset(demo_h5)
    assert validate_dataset(str(demo_h5)).ok  # the dimension scales are no arrays of the dataset
    for tid in dataset.trial_ids:
        trial = dataset.trial(tid)
        assert set(trial.arrays) == set(uwlpd.open_dataset(demo).trial(tid).arrays)
        ds = xr.open_dataset(demo_h5, engine="h5netcdf", group=f"trials/{tid}")
        check_trial_node(ds, trial)
        assert set(ds.data_vars) == {"color", "depth", "thermal"}  # the scales are dimensions, not variables
        labels = xr.open_dataset(demo_h5, engine="h5netcdf", group=f"trials/{tid}/labels")
        assert labels["liquid"].dims == ("frame", "y", "x")
        np.testing.assert_array_equal(labels["liquid"].values, trial.labels.liquid[:])


@pytest.mark.parametrize("which", ["zarr", "hdf5"])
def test_trial_to_xarray_matches_the_arrays(demo: Path, demo_h5: Path, which: str) -> None:
    dataset = uwlpd.open_dataset(demo if which == "zarr" else demo_h5)
    trial = dataset.trial(dataset.trial_ids[0])
    ds = trial.to_xarray()
    check_trial_node(ds, trial)
    assert set(ds.data_vars) == {"color", "depth", "thermal", "liquid", "valid", "frame_index"}
    np.testing.assert_array_equal(ds["liquid"].isel(frame=[1, 3]).values, trial.labels.liquid[[1, 3]])
    assert float(ds["thermal"][2, 5, 7]) == pytest.approx(float(trial.thermal_c(2)[5, 7]), abs=1e-4)
    assert ds.attrs["trial_id"] == trial.id and ds.attrs["domain"] == "robot"
    raw = trial.to_xarray(decode=False)
    assert raw["thermal"].dtype == np.uint16 and raw["time_ns"].dtype == np.int64


def _write_as_before_1_4(path: Path, info: DatasetInfo, monkeypatch: pytest.MonkeyPatch) -> None:
    """A dataset with the array metadata format 1.3 wrote: thermal on y/x, time_ns in "ns", no CF extras."""
    monkeypatch.setitem(layout.DIM_NAMES, "h", "y")
    monkeypatch.setitem(layout.DIM_NAMES, "w", "x")
    for name, spec in layout.TRIAL_ARRAYS.items():
        old = {k: v for k, v in spec.attrs.items() if k not in ("coordinates", "standard_name", "calendar",
                                                                 "flag_values", "flag_meanings")}
        units = "ns" if name == "time_ns" else spec.units
        monkeypatch.setitem(layout.TRIAL_ARRAYS, name, dataclasses.replace(spec, attrs=old, units=units, names=None))
    with uwlpd.create_dataset(path, info) as writer:
        writer.add_trial(*make_robot("r0", frames=5))


def test_datasets_written_before_1_4_still_open(tmp_path: Path, info: DatasetInfo,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    old = tmp_path / "old.zarr"
    with monkeypatch.context() as patch:
        _write_as_before_1_4(old, info, patch)
    dims = json.loads((old / "trials" / "r0" / "thermal" / "zarr.json").read_text())["dimension_names"]
    assert dims == ["frame", "y", "x"]
    report = validate_dataset(str(old))
    assert report.ok, report.problems  # the old time units are still valid
    trial = uwlpd.open_dataset(old).trial("r0")
    assert trial.time_ns.attrs["units"] == "ns"
    ds = trial.to_xarray()  # the names and CF attributes of 1.4, whatever was stored
    assert ds["thermal"].dims == ("frame", "thermal_y", "thermal_x")
    np.testing.assert_array_equal(ds["time_ns"].values.astype(np.int64), trial.time_ns[:])
    np.testing.assert_allclose(ds["thermal"].values, expected_celsius(trial.thermal[:]), rtol=0, atol=1e-9)


def test_to_xarray_without_xarray_names_the_install(demo: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    trial = uwlpd.open_dataset(demo).trial(uwlpd.open_dataset(demo).trial_ids[0])
    monkeypatch.setitem(sys.modules, "xarray", None)
    with pytest.raises(MissingDependencyError, match=r"pip install 'uwlpd\[xarray\]'"):
        trial.to_xarray()
