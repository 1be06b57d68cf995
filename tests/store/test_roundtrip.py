"""Zarr -> HDF5 -> Zarr is lossless, and datasets open with plain zarr and plain h5py."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
import zarr

import uwlpd
from uwlpd.errors import DatasetExistsError
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.store.convert import convert_dataset
from uwlpd.store.hdf5_backend import SCALE_ATTRS

from ..conftest import make_robot, make_sim
from .test_conformance import calibration_meta


@pytest.fixture
def source(tmp_path: Path, info: DatasetInfo) -> Path:
    path = tmp_path / "a.zarr"
    with uwlpd.create_dataset(path, info) as w:
        w.add_calibration(calibration_meta(), np.arange(8).reshape(4, 2), np.arange(8).reshape(4, 2) + 0.5)
        for i in range(3):
            meta, arrays = make_robot(f"r{i}", seed=i, frames=35)
            w.add_trial(meta.model_copy(update={"calibration_id": "cal-1"}), arrays,
                        array_attrs={"thermal": {"camera": "ICI 8640P", "scale_factor": 0.04}})
        w.add_trial(*make_sim("s0"))
    return path


def zarr_tree(path: Path) -> dict[str, Any]:
    """Every group's and array's attrs, and every array's dtype and data, read with plain zarr."""
    root = zarr.open_group(path, mode="r")
    out: dict[str, Any] = {"/": dict(root.attrs)}
    for name, node in root.members(max_depth=None):
        if isinstance(node, zarr.Array):
            out[name] = (dict(node.attrs), str(node.dtype), node[...], tuple(node.metadata.dimension_names or ()))
        else:
            out[name] = dict(node.attrs)
    return out


def h5_tree(path: Path) -> dict[str, Any]:
    """The same, read with plain h5py, decoding the JSON-encoded attributes."""
    def attrs(obj: Any) -> dict[str, Any]:
        raw = {k: v for k, v in obj.attrs.items() if k not in SCALE_ATTRS}
        encoded = json.loads(raw.pop("uwlpd_json_attrs", "[]"))
        return {k: (json.loads(v) if k in encoded else (v.item() if isinstance(v, np.generic) else v))
                for k, v in raw.items()}

    out: dict[str, Any] = {}
    with h5py.File(path, "r") as f:
        out["/"] = attrs(f)

        def visit(name: str, obj: Any) -> None:
            if not isinstance(obj, h5py.Dataset):
                out[name] = attrs(obj)
            elif not h5py.h5ds.is_scale(obj.id):  # dimension scales name the axes (below), they hold no data
                dims = tuple(next((sc.name.rsplit("/", 1)[-1] for sc in dim.values()), "") for dim in obj.dims)
                out[name] = (attrs(obj), str(obj.dtype), obj[...], dims)

        f.visititems(visit)
    return out


def assert_same_tree(a: dict[str, Any], b: dict[str, Any]) -> None:
    assert sorted(a) == sorted(b)
    for key in a:
        if isinstance(a[key], tuple):
            assert a[key][0] == b[key][0], key
            assert a[key][1] == b[key][1], key
            np.testing.assert_array_equal(a[key][2], b[key][2], err_msg=key)
            assert a[key][3] == b[key][3], key  # the same dimension names
        else:
            assert _without_record(a[key]) == _without_record(b[key]), key
            assert _record_core(a[key]) == _record_core(b[key]), key


def _without_record(attrs: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in attrs.items() if k != "uwlpd_commit"}


def _record_core(attrs: dict[str, Any]) -> Any:
    """What a commit record says independent of the backend: the metadata crc and each array."""
    record = attrs.get("uwlpd_commit")
    if record is None:
        return None
    arrays = {n: {k: e[k] for k in ("shape", "dtype", "codec")} for n, e in record["arrays"].items()}
    return record["attrs_crc32c"], arrays


def test_zarr_hdf5_zarr_identical(source: Path, tmp_path: Path) -> None:
    h5 = tmp_path / "b.h5"
    back = tmp_path / "c.zarr"
    assert convert_dataset(source, h5) == 4
    assert convert_dataset(h5, back) == 4
    original = zarr_tree(source)
    assert_same_tree(original, zarr_tree(back))
    assert_same_tree(original, h5_tree(h5))
    assert original["trials/r1/thermal"][0]["camera"] == "ICI 8640P"


def test_plain_zarr_reads_a_dataset(source: Path) -> None:
    root = zarr.open_group(source, mode="r")
    assert root.attrs["uwlpd_format"] == "1.4"
    assert root.attrs["dataset"]["name"] == "test"
    trial = root["trials/r0"]
    assert trial.attrs["variables"]["arm"] in ("left", "right") and trial.attrs["complete"] is True
    color = trial["color"]
    assert color.dtype == np.uint8 and color.shape == (35, 12, 16, 3)
    np.testing.assert_array_equal(color[34], make_robot("r0", seed=0, frames=35)[1]["color"][34])
    assert trial["depth"].attrs["units"] == "mm"
    assert root["calibrations/cal-1"].attrs["affine"] == [[1.0, 0.0, 2.5], [0.0, 1.0, -1.0]]


def test_plain_h5py_reads_a_dataset(source: Path, tmp_path: Path) -> None:
    h5 = tmp_path / "b.h5"
    convert_dataset(source, h5)
    with h5py.File(h5, "r") as f:
        assert f.attrs["uwlpd_format"] == "1.4"
        assert json.loads(f.attrs["dataset"])["name"] == "test"
        trial = f["trials/r0"]
        assert json.loads(trial.attrs["variables"])["fill"] in (0, 30, 60, 90)
        assert bool(trial.attrs["complete"]) is True
        np.testing.assert_array_equal(trial["labels/liquid"][7],
                                      make_robot("r0", seed=0, frames=35)[1]["labels/liquid"][7])
        assert trial["depth"].attrs["units"] == "mm" and trial["depth"].dtype == np.uint16
        assert trial["depth"].compression == "gzip"


def test_convert_refuses_existing_destination(source: Path, tmp_path: Path) -> None:
    target = tmp_path / "b.h5"
    target.write_bytes(b"precious")
    with pytest.raises(DatasetExistsError):
        convert_dataset(source, target)
    assert target.read_bytes() == b"precious"


def test_damaged_hdf5_chunk_is_a_corrupt_data_error(tmp_path: Path, info: DatasetInfo) -> None:
    """A chunk whose deflate stream is damaged: the read names the file and the array."""
    from uwlpd.errors import CorruptDataError

    path = tmp_path / "d.h5"
    with uwlpd.create_dataset(path, info) as w:
        w.add_trial(*make_robot("r0"))
    with h5py.File(path) as h5:
        chunk = h5["trials/r0/depth"].id.get_chunk_info(0)
    raw = bytearray(path.read_bytes())
    middle = chunk.byte_offset + chunk.size // 2
    raw[middle:middle + 4] = bytes(b ^ 0xFF for b in raw[middle:middle + 4])  # zlib's adler32 no longer matches
    path.write_bytes(bytes(raw))
    damaged = r"d\.h5: /trials/r0/depth cannot be read"
    with uwlpd.open_dataset(path) as ds, pytest.raises(CorruptDataError, match=damaged):
        ds.trials["r0"].depth[0]


def test_hdf5_uncompressed_chunks_carry_a_checksum(tmp_path: Path, info: DatasetInfo) -> None:
    """Color is stored without deflate (no adler32 of its own): Fletcher-32 catches a flipped byte."""
    from uwlpd.errors import CorruptDataError

    path = tmp_path / "c.h5"
    with uwlpd.create_dataset(path, info) as w:
        w.add_trial(*make_robot("r0"))
    with h5py.File(path) as h5:
        color = h5["trials/r0/color"]
        assert color.compression is None and color.fletcher32
        chunk = color.id.get_chunk_info(1)
    raw = bytearray(path.read_bytes())
    raw[chunk.byte_offset + 100] ^= 0x01
    path.write_bytes(bytes(raw))
    with uwlpd.open_dataset(path) as ds:
        ds.trials["r0"].color[0]  # the other chunks read as before
        with pytest.raises(CorruptDataError, match="color cannot be read"):
            ds.trials["r0"].color[1]
