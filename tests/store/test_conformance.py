"""One conformance suite that every storage backend passes (subclassed per backend below)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
import zarr

import uwlpd
from uwlpd.errors import (
    CorruptDataError,
    DatasetExistsError,
    DatasetNotFoundError,
    FormatVersionError,
    InvalidTrialIdError,
    LayoutError,
    MetadataError,
    NotADatasetError,
    NoTemperatureError,
    ReadOnlyError,
    TrialExistsError,
    TrialNotFoundError,
    WriteError,
)
from uwlpd.meta.calibration import CalibrationMeta
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.meta.radiometry import CENTIKELVIN, PRESETS, RELATIVE
from uwlpd.store import layout
from uwlpd.store.validate import validate_dataset

from ..conftest import make_robot, make_sim, tree_digest


class FailingArray:
    """Array-like that raises after ``ok_blocks`` blocks have been read."""

    def __init__(self, data: np.ndarray, ok_blocks: int = 1) -> None:
        self._data = data
        self.shape, self.dtype = data.shape, data.dtype
        self._left = ok_blocks

    def __getitem__(self, key: Any) -> np.ndarray:
        if self._left == 0:
            raise RuntimeError("disk on fire")
        self._left -= 1
        return self._data[key]


def calibration_meta(cid: str = "cal-1") -> CalibrationMeta:
    return CalibrationMeta(
        calibration_id=cid, affine=[[1.0, 0.0, 2.5], [0.0, 1.0, -1.0]], rmse_px=0.25,
        frame_rmse_px={"f0": 0.2, "f1": 0.3}, frames_used=["f0", "f1"], color_size=[16, 12],
        thermal_size=[16, 12], source="board.mcap",
    )


class BackendConformance:
    """Behaviour every backend must show. Subclasses set ``suffix`` and the raw-edit hooks."""

    suffix: str

    @pytest.fixture
    def path(self, tmp_path: Path) -> Path:
        return tmp_path / f"ds{self.suffix}"

    @pytest.fixture
    def filled(self, path: Path, info: DatasetInfo) -> Path:
        with uwlpd.create_dataset(path, info) as w:
            for i in range(3):
                meta, arrays = make_robot(f"r{i}", seed=i, frames=40 if i == 0 else 5,
                                          source=["mug", "cup", "bottle"][i], fill=[60, 90, 30][i])
                w.add_trial(meta, arrays)
            w.add_trial(*make_sim("s0"))
            w.add_calibration(calibration_meta(), np.ones((4, 2)), np.zeros((4, 2)))
        return path

    # -- raw edits (bypassing uwlpd), per backend -------------------------------------------

    def set_root_attr(self, path: Path, key: str, value: Any) -> None:
        raise NotImplementedError

    def delete_array(self, path: Path, trial: str, name: str) -> None:
        raise NotImplementedError

    def replace_with_float(self, path: Path, trial: str, name: str) -> None:
        raise NotImplementedError

    def set_group_attr(self, path: Path, group: str, key: str, value: Any) -> None:
        raise NotImplementedError

    def set_trial_attr(self, path: Path, trial: str, key: str, value: Any) -> None:
        self.set_group_attr(path, f"trials/{trial}", key, value)

    def make_foreign(self, path: Path) -> None:
        raise NotImplementedError

    def raw_array_attrs(self, path: Path, trial: str, name: str) -> dict[str, Any]:
        """An array's attributes read with the plain library (zarr or h5py), as Python values."""
        raise NotImplementedError

    def drop_array_attrs(self, path: Path, trial: str, name: str, keys: tuple[str, ...]) -> None:
        raise NotImplementedError

    # -- writing and reading ---------------------------------------------------------------

    def test_arrays_and_meta_round_trip(self, filled: Path) -> None:
        _, expected = make_robot("r0", seed=0, frames=40, source="mug", fill=60)
        with uwlpd.open_dataset(filled) as ds:
            assert ds.format == ("hdf5" if self.suffix == ".h5" else "zarr")
            assert ds.trial_ids == ["r0", "r1", "r2", "s0"]
            trial = ds.trials["r0"]
            assert trial.meta.variables.source == "mug" and trial.meta.variables.fill == 60
            for name, array in expected.items():
                stored = trial[name]
                assert stored.dtype == array.dtype, name
                np.testing.assert_array_equal(np.asarray(stored), array)
            assert trial.depth.attrs["units"] == "mm"
            assert trial.thermal.attrs["scale_factor"] == 0.01
            np.testing.assert_allclose(trial.thermal_c(3), expected["thermal"][3] * 0.01 - 273.15, rtol=1e-6)
            sim = ds.trials["s0"]
            assert sim.domain == "sim" and set(sim.labels) == {"liquid", "liquid_all", "objects"}

    # -- thermal radiometry -----------------------------------------------------------------

    @pytest.fixture
    def profiled(self, path: Path, info: DatasetInfo) -> Path:
        """Trials ``lin`` (0.1 K/count) and ``rel`` (relative) with hand-picked counts in frame 1."""
        with uwlpd.create_dataset(path, info) as w:
            for tid, profile in (("lin", PRESETS["decikelvin"]), ("rel", RELATIVE)):
                meta, arrays = make_robot(tid)
                arrays["thermal"][1, 0, :4] = [2981, 3000, 0, 65535]
                w.add_trial(meta.model_copy(update={"thermal_radiometry": profile}), arrays,
                            array_attrs={"thermal": {"camera": "test"}})
        return path

    def test_linear_radiometry_by_hand(self, profiled: Path) -> None:
        with uwlpd.open_dataset(profiled) as ds:
            trial = ds.trials["lin"]
            assert trial.meta.thermal_radiometry == trial.thermal_radiometry == PRESETS["decikelvin"]
            # 0.1 K/count: 2981 -> 298.1 K = 24.95 C, 3000 -> 300 K = 26.85 C, 0 -> -273.15 C,
            # 65535 -> 6553.5 K = 6280.35 C
            np.testing.assert_allclose(trial.thermal_c(1)[0, :4], [24.95, 26.85, -273.15, 6280.35], atol=2e-3)
            assert trial.thermal_c(slice(0, 2)).dtype == np.float32
        raw = self.raw_array_attrs(profiled, "lin", "thermal")
        assert {k: raw[k] for k in ("units", "scale_factor", "add_offset", "raw_units", "radiometry", "camera")} == {
            "units": "degC", "scale_factor": 0.1, "add_offset": -273.15, "raw_units": "dK", "radiometry": "linear",
            "camera": "test"}

    def test_relative_radiometry_has_no_temperature(self, profiled: Path) -> None:
        with uwlpd.open_dataset(profiled) as ds:
            trial = ds.trials["rel"]
            assert trial.meta.thermal_radiometry == trial.thermal_radiometry == RELATIVE
            assert list(trial.thermal[1][0, :4]) == [2981, 3000, 0, 65535]
            with pytest.raises(NoTemperatureError, match=r"trial 'rel'.*relative.*trial\.thermal\[frames\]"):
                trial.thermal_c(1)
            assert ds.query('thermal_radiometry.kind == "relative"') == ["rel"]
        raw = self.raw_array_attrs(profiled, "rel", "thermal")
        assert raw["units"] == "1" and raw["radiometry"] == "relative" and raw["camera"] == "test"
        assert "scale_factor" not in raw and "add_offset" not in raw and "raw_units" not in raw
        assert validate_dataset(str(profiled)).ok

    def test_attrs_that_contradict_the_profile_are_refused(self, profiled: Path) -> None:
        meta, arrays = make_robot("bad")
        with uwlpd.DatasetWriter.open(profiled) as ds:
            with pytest.raises(LayoutError, match=r"scale_factor=0\.01 contradict.*linear 0\.1 K/count"):
                ds.add_trial(meta.model_copy(update={"thermal_radiometry": PRESETS["decikelvin"]}), arrays,
                             array_attrs={"thermal": {"scale_factor": 0.01}})
            with pytest.raises(LayoutError, match="units='degC'"):
                ds.add_trial(meta.model_copy(update={"thermal_radiometry": RELATIVE}), arrays,
                             array_attrs={"thermal": {"units": "degC"}})
            assert "bad" not in ds.trial_ids()

    def test_trials_without_a_profile_read_as_centikelvin(self, filled: Path) -> None:
        _, expected = make_robot("r1", seed=1)
        self.drop_array_attrs(filled, "r1", "thermal", layout.RADIOMETRY_KEYS)  # as before profiles existed
        with uwlpd.open_dataset(filled) as ds:
            trial = ds.trials["r1"]
            assert trial.meta.thermal_radiometry is None and trial.thermal_radiometry == CENTIKELVIN
            np.testing.assert_allclose(trial.thermal_c(2), expected["thermal"][2] * 0.01 - 273.15, atol=2e-3)

    def test_lazy_frame_access(self, filled: Path) -> None:
        _, expected = make_robot("r0", seed=0, frames=40, source="mug", fill=60)
        with uwlpd.open_dataset(filled) as ds:
            color = ds.trials["r0"].color
            assert color.shape == (40, 12, 16, 3) and len(color) == 40
            for key in (3, -1, slice(10, 20), slice(30, 40), slice(1, 39, 7), (5, slice(2, 4))):
                np.testing.assert_array_equal(color[key], expected["color"][key])
            np.testing.assert_array_equal(ds.trials["r0"].labels.liquid[31:33],
                                          expected["labels/liquid"][31:33])

    def test_calibration_round_trip(self, filled: Path) -> None:
        with uwlpd.open_dataset(filled) as ds:
            cal = ds.calibrations["cal-1"]
            assert cal.meta == calibration_meta()
            assert cal.points_color.dtype == np.float32 and cal.points_color.shape == (4, 2)
            np.testing.assert_array_equal(cal.affine, [[1, 0, 2.5], [0, 1, -1]])

    def test_append_mode(self, filled: Path) -> None:
        with uwlpd.DatasetWriter.open(filled) as ds:
            ds.add_trial(*make_robot("r9", seed=9, source="mug", fill=90))
            assert "r9" in ds.trial_ids()
        with uwlpd.open_dataset(filled) as ds:
            assert "r9" in ds.query('source == "mug" and fill == 90')

    def test_dataset_cannot_write(self, filled: Path) -> None:
        with pytest.raises(ReadOnlyError, match=r"DatasetWriter\.open"):
            uwlpd.open_dataset(filled, mode="a")
        with uwlpd.open_dataset(filled) as ds:
            assert not hasattr(ds, "add_trial") and not hasattr(ds, "writer")
            with pytest.raises(ReadOnlyError):
                ds.backend.set_group_attrs(layout.CATALOG, {})
            with pytest.raises(ReadOnlyError):
                ds.backend.begin_group(layout.TRIALS, "r9", overwrite=False)
        assert validate_dataset(str(filled)).ok

    def test_query_and_counts(self, filled: Path) -> None:
        with uwlpd.open_dataset(filled) as ds:
            assert ds.query('source == "mug" and fill >= 60') == ["r0"] + (["s0"] if
                ds.trials["s0"].meta.variables.source == "mug" and ds.trials["s0"].meta.variables.fill >= 60 else [])
            assert ds.query('domain == "robot" and fill in [30, 90]') == ["r1", "r2"]
            assert ds.counts()["robot"]["fill"] == {"30": 1, "60": 1, "90": 1}

    # -- atomicity -------------------------------------------------------------------------

    def test_failed_write_leaves_dataset_as_it_was(self, filled: Path) -> None:
        before = tree_digest(filled)
        meta, arrays = make_robot("r5", frames=70)
        arrays["depth"] = FailingArray(arrays["depth"], ok_blocks=1)  # type: ignore[assignment]
        with pytest.raises(WriteError, match="r5"), uwlpd.DatasetWriter.open(filled) as ds:
            ds.add_trial(meta, arrays)
        assert tree_digest(filled) == before
        with uwlpd.open_dataset(filled) as ds:
            assert "r5" not in ds.trials and ds.catalog_is_current()

    def test_failed_overwrite_keeps_old_trial(self, filled: Path) -> None:
        before = tree_digest(filled)
        meta, arrays = make_robot("r1", seed=7, frames=70)
        arrays["color"] = FailingArray(arrays["color"], ok_blocks=2)  # type: ignore[assignment]
        with pytest.raises(WriteError), uwlpd.DatasetWriter.open(filled) as ds:
            ds.add_trial(meta, arrays, overwrite=True)
        assert tree_digest(filled) == before

    def test_existing_trial_needs_overwrite(self, filled: Path) -> None:
        meta, arrays = make_robot("r1", seed=3, frames=6, source="mug", fill=0)
        with uwlpd.DatasetWriter.open(filled) as ds:
            with pytest.raises(TrialExistsError, match="r1"):
                ds.add_trial(meta, arrays)
            ds.add_trial(meta, arrays, overwrite=True)
        with uwlpd.open_dataset(filled) as ds:
            assert len(ds.trials["r1"]) == 6
            assert ds.query("fill == 0") == ["r1"] and ds.catalog_is_current()

    def test_invalid_input_touches_nothing(self, filled: Path) -> None:
        before = tree_digest(filled)
        meta, arrays = make_robot("r7")
        bad_meta = meta.model_dump(mode="json")
        bad_meta["variables"]["source"] = "teapot"
        with uwlpd.DatasetWriter.open(filled) as ds:
            with pytest.raises(MetadataError, match=r"source.*teapot|teapot.*source"):
                ds.add_trial(bad_meta, arrays)
            with pytest.raises(LayoutError, match="'depth' has dtype float32, expected uint16"):
                ds.add_trial(meta, {**arrays, "depth": arrays["depth"].astype(np.float32)})
            with pytest.raises(LayoutError, match="required array 'thermal' is missing"):
                ds.add_trial(meta, {k: v for k, v in arrays.items() if k != "thermal"})
            with pytest.raises(LayoutError, match="labels/valid"):
                ds.add_trial(meta, {**arrays, "labels/valid": arrays["labels/valid"][:, :5]})
            for bad_id in ("../evil", ".hidden", "a/b", "", "x" * 129):
                with pytest.raises(InvalidTrialIdError):
                    ds.add_trial({**meta.model_dump(mode="json"), "trial_id": bad_id}, arrays)
        assert tree_digest(filled) == before

    def test_create_refuses_existing(self, filled: Path, info: DatasetInfo) -> None:
        with pytest.raises(DatasetExistsError):
            uwlpd.create_dataset(filled, info)

    # -- catalog ---------------------------------------------------------------------------

    def test_catalog_rebuilt_when_stale(self, filled: Path) -> None:
        with uwlpd.DatasetWriter.open(filled) as ds:
            ds.backend.set_group_attrs(layout.CATALOG, {layout.CATALOG_ROWS_ATTR: []})
        with uwlpd.open_dataset(filled) as ds:
            assert not ds.catalog_is_current()
            assert ds.query('fill == 90') == ["r1"] + (["s0"] if ds.trials["s0"].meta.variables.fill == 90 else [])
        with uwlpd.DatasetWriter.open(filled) as ds:
            ds.rebuild_catalog()
        with uwlpd.open_dataset(filled) as ds:
            assert ds.catalog_is_current()

    # -- opening errors --------------------------------------------------------------------

    def test_missing_dataset(self, tmp_path: Path) -> None:
        with pytest.raises(DatasetNotFoundError):
            uwlpd.open_dataset(tmp_path / f"nothing{self.suffix}")

    def test_not_a_dataset(self, tmp_path: Path) -> None:
        path = tmp_path / f"foreign{self.suffix}"
        self.make_foreign(path)
        with pytest.raises(NotADatasetError, match="uwlpd_format"):
            uwlpd.open_dataset(path)

    @pytest.mark.parametrize(("version", "opens"), [("1.0", True), ("1.9", True), ("2.0", False), ("0.9", False)])
    def test_format_versions(self, filled: Path, version: str, opens: bool) -> None:
        self.set_root_attr(filled, layout.FORMAT_ATTR, version)
        if opens:
            with uwlpd.open_dataset(filled) as ds:
                assert ds.format_version == tuple(int(p) for p in version.split("."))
                assert len(ds.trials["r0"]) == 40
        else:
            with pytest.raises(FormatVersionError, match=f"format {version}.*format {version[0]}.x"):
                uwlpd.open_dataset(filled)

    def test_newer_minor_ignores_new_fields(self, filled: Path) -> None:
        self.set_root_attr(filled, layout.FORMAT_ATTR, "1.5")
        self.set_trial_attr(filled, "r0", "future_field", {"x": 1})
        self.set_group_attr(filled, "calibrations/cal-1", "future_field", [1, 2])
        with uwlpd.open_dataset(filled) as ds:
            assert ds.trials["r0"].meta.variables.source == "mug"
            assert ds.calibrations["cal-1"].meta == calibration_meta()
        self.set_root_attr(filled, layout.FORMAT_ATTR, "1.0")
        with uwlpd.open_dataset(filled) as ds, pytest.raises(MetadataError, match="future_field"):
            ds.trials["r0"]
        with uwlpd.open_dataset(filled) as ds, pytest.raises(MetadataError, match="future_field"):
            ds.calibrations["cal-1"]

    def test_missing_array_named(self, filled: Path) -> None:
        self.delete_array(filled, "r1", "labels/valid")
        with uwlpd.open_dataset(filled) as ds:
            with pytest.raises(CorruptDataError, match=r"trial 'r1': array\(s\) 'labels/valid' were committed but are "
                               "missing"):
                ds.trials["r1"]
            assert len(ds.trials["r2"]) == 5

    def test_wrong_dtype_named(self, filled: Path) -> None:
        self.replace_with_float(filled, "r2", "depth")
        with uwlpd.open_dataset(filled) as ds, pytest.raises(LayoutError, match=r"'r2'.*'depth'.*float32"):
            ds.trials["r2"]

    def test_unknown_trial(self, filled: Path) -> None:
        with uwlpd.open_dataset(filled) as ds, pytest.raises(TrialNotFoundError, match="nope"):
            ds.trials["nope"]


class TestZarrBackend(BackendConformance):
    suffix = ".zarr"

    def set_root_attr(self, path: Path, key: str, value: Any) -> None:
        zarr.open_group(path, mode="r+").attrs[key] = value

    def delete_array(self, path: Path, trial: str, name: str) -> None:
        del zarr.open_group(path, mode="r+")[f"trials/{trial}/{name}"]

    def replace_with_float(self, path: Path, trial: str, name: str) -> None:
        group = zarr.open_group(path, mode="r+")[f"trials/{trial}"]
        shape = group[name].shape
        del group[name]
        group.create_array(name, shape=shape, dtype="float32")

    def set_group_attr(self, path: Path, group: str, key: str, value: Any) -> None:
        zarr.open_group(path, mode="r+")[group].attrs[key] = value

    def make_foreign(self, path: Path) -> None:
        zarr.open_group(path, mode="w", attributes={"hello": "world"}).create_array("x", shape=(3,), dtype="i4")

    def raw_array_attrs(self, path: Path, trial: str, name: str) -> dict[str, Any]:
        return dict(zarr.open_group(path, mode="r")[f"trials/{trial}/{name}"].attrs)

    def drop_array_attrs(self, path: Path, trial: str, name: str, keys: tuple[str, ...]) -> None:
        array = zarr.open_group(path, mode="r+")[f"trials/{trial}/{name}"]
        array.attrs.put({k: v for k, v in array.attrs.items() if k not in keys})

    def test_partial_write_is_hidden(self, filled: Path) -> None:
        partial = filled / "trials" / f"{layout.PARTIAL_PREFIX}r8-abc"
        zarr.open_group(partial, mode="w", attributes={"complete": False})
        with uwlpd.open_dataset(filled) as ds:
            assert "r8" not in ds.trials and ".partial-r8-abc" not in ds.trial_ids


class TestHdf5Backend(BackendConformance):
    suffix = ".h5"

    def _edit(self, path: Path) -> h5py.File:
        return h5py.File(path, "r+")

    def set_root_attr(self, path: Path, key: str, value: Any) -> None:
        with self._edit(path) as f:
            f.attrs[key] = value

    def delete_array(self, path: Path, trial: str, name: str) -> None:
        with self._edit(path) as f:
            del f[f"trials/{trial}/{name}"]

    def replace_with_float(self, path: Path, trial: str, name: str) -> None:
        with self._edit(path) as f:
            shape = f[f"trials/{trial}/{name}"].shape
            del f[f"trials/{trial}/{name}"]
            f.create_dataset(f"trials/{trial}/{name}", shape=shape, dtype="float32")

    def set_group_attr(self, path: Path, group_path: str, key: str, value: Any) -> None:
        with self._edit(path) as f:
            group = f[group_path]
            group.attrs[key] = json.dumps(value)
            encoded = [*json.loads(group.attrs["uwlpd_json_attrs"]), key]
            group.attrs["uwlpd_json_attrs"] = json.dumps(encoded)

    def make_foreign(self, path: Path) -> None:
        with h5py.File(path, "w") as f:
            f["x"] = np.arange(3)

    def raw_array_attrs(self, path: Path, trial: str, name: str) -> dict[str, Any]:
        with h5py.File(path, "r") as f:
            attrs = dict(f[f"trials/{trial}/{name}"].attrs)
        return {k: (v.item() if isinstance(v, np.generic) else v) for k, v in attrs.items()}

    def drop_array_attrs(self, path: Path, trial: str, name: str, keys: tuple[str, ...]) -> None:
        with self._edit(path) as f:
            attrs = f[f"trials/{trial}/{name}"].attrs
            for key in keys:
                if key in attrs:
                    del attrs[key]

    def test_session_is_one_replace(self, filled: Path) -> None:
        before = tree_digest(filled)
        with uwlpd.DatasetWriter.open(filled) as ds:
            ds.add_trial(*make_robot("r8"))
            assert tree_digest(filled) == before  # nothing visible until the session ends
        assert tree_digest(filled) != before
        assert [p.name for p in filled.parent.iterdir()] == [filled.name]
