"""docs/format.md: the tree, the xarray and plain-zarr snippets, the color codec commands and a
commit record, each against datasets the docs' own commands make."""

from __future__ import annotations

import importlib.metadata
import json
import re
import tomllib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.docs.markdown import ROOT, exec_snippet, find, runs
from tests.docs.shell import fill, synopsis_lines, uwlpd

CODECS = "uwlpd ingest REC... --calibration calib.json"
TREE = "/                         attrs"


@pytest.fixture(scope="module")
def codec_room(workspace: Path) -> Iterator[Path]:
    """docs/format.md's color codec commands, run in a room that has ``calib.json``, a recording
    (``REC...``: one demo recording) and simulated renders (``RENDERS...``: ``uwlpd synth sim``)."""
    path = workspace / "rooms" / "codecs"
    path.mkdir(parents=True)
    (path / "calib.json").symlink_to(workspace / "uwlpd-demo" / "calibration" / "calib.json")
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(path)
        uwlpd(["synth", "sim", "renders", "--renders", "1", "--frames", "4", "--size", "80x60"])
        values = {"REC...": str(workspace / "uwlpd-demo" / "raw" / "synth-0000-0000"),
                  "RENDERS...": [str(p) for p in sorted((path / "renders").iterdir())]}
        for line in synopsis_lines(find("docs/format.md", CODECS).text):
            uwlpd(fill(line.split(), values))
        yield path


@runs(("docs/format.md", CODECS))
def test_the_color_codec_commands_store_the_codecs_they_name(codec_room: Path) -> None:
    for name, codec in (("ds.zarr", "jpeg:90"), ("sim.zarr", "jpegxl:lossless"), ("small.zarr", "jpeg:90")):
        info = json.loads(uwlpd(["info", str(codec_room / name), "--json"]).stdout)
        assert info["color_codec"] == codec and info["trials"] == 1, (name, info)


def _tree_lines(block: str) -> list[tuple[str, str, str, bool]]:
    """(name, shape, dtype, sim only) of each array line of the tree."""
    rows = []
    for line in block.splitlines():
        match = re.match(r"^\s+(?P<name>[\w/]+)\s+\((?P<shape>[^)]*)\)\s+(?P<dtype>[a-z]\w*)?", line)
        if match and match["name"] != "cache":
            rows.append((match["name"], match["shape"], match["dtype"] or "", "sim only" in line))
    return rows


def _check_array(array: Any, shape: str, dtype: str, sizes: dict[str, int], where: str) -> None:
    dims = [d.strip() for d in shape.split(",") if d.strip()]
    assert len(array.shape) == len(dims), (where, array.shape, shape)
    for dim, size in zip(dims, array.shape, strict=True):
        if dim.isdigit():
            assert size == int(dim), (where, array.shape, shape)
        else:
            assert sizes.setdefault(dim, size) == size, (where, dim, sizes[dim], size)
    if dtype:
        assert str(array.dtype) == dtype, (where, array.dtype, dtype)


@runs(("docs/format.md", TREE))
def test_the_tree_is_what_a_robot_and_a_sim_dataset_hold(demo_dataset: str, codec_room: Path) -> None:
    import zarr

    lines = _tree_lines(find("docs/format.md", TREE).text)
    assert [n for n, *_ in lines][:2] == ["points_color", "points_thermal"] and len(lines) == 11, lines
    for path, domain in ((demo_dataset, "robot"), (str(codec_room / "sim.zarr"), "sim")):
        root = zarr.open_group(path, mode="r")
        assert root.attrs["uwlpd_format"] == "1.4" and "name" in root.attrs["dataset"]
        assert isinstance(root["catalog"].attrs["rows"], list)
        for cid, calib in root["calibrations"].groups():
            for name, shape, dtype, _ in lines[:2]:
                _check_array(calib[name], shape, dtype, {}, f"{path} calibrations/{cid}/{name}")
        for tid, trial in root["trials"].groups():
            assert trial.attrs["complete"] is True and trial.attrs["domain"] == domain
            sizes: dict[str, int] = {}
            for name, shape, dtype, sim_only in lines[2:]:
                present = name in trial
                needed = {"robot": not sim_only, "sim": sim_only or name in ("time_ns", "color", "labels/liquid")}
                assert present or not needed[domain], f"{path} trials/{tid} lacks {name}"
                if present:
                    _check_array(trial[name], shape, dtype, sizes, f"{path} trials/{tid}/{name}")


@runs(("docs/format.md", "import xarray as xr"))
def test_the_xarray_snippet_opens_the_dataset_and_its_hdf5_copy(room: Callable[..., Path], demo_dataset: str) -> None:
    pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    where = room("xarray")
    (where / "dataset.zarr").symlink_to(demo_dataset)
    uwlpd(["convert", "dataset.zarr", "dataset.h5"])
    snippet = find("docs/format.md", "import xarray as xr").text.replace("<trial_id>", "synth-0000-0000")
    thermal, from_h5 = exec_snippet(snippet, "docs/format.md", {})
    assert thermal.dims == ("frame", "thermal_y", "thermal_x") and str(thermal.dtype).startswith("float")  # type: ignore[attr-defined]
    assert set(from_h5.data_vars) >= {"color", "depth", "thermal"}  # type: ignore[attr-defined]
    np.testing.assert_allclose(from_h5["thermal"].values, thermal.values)  # type: ignore[attr-defined]


@runs(("docs/format.md", "pip install uwlpd"), ("docs/format.md", "import zarr"))
def test_plain_zarr_decodes_a_jpeg_frame_once_uwlpd_is_installed(codec_room: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """What ``pip install uwlpd`` registers: the entry points pyproject.toml declares, each loading
    a zarr codec of that name (an editable install made before they were declared lacks them, so
    the declaration is read, not the environment's metadata); then the snippet as written."""
    import zarr.abc.codec

    import uwlpd

    assert find("docs/format.md", "pip install uwlpd").text.split() == ["pip", "install", "uwlpd"]
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    points = project["entry-points"]["zarr.codecs"]
    assert sorted(points) == ["uwlpd.jpeg", "uwlpd.jpegxl"]
    for name, value in points.items():
        codec = importlib.metadata.EntryPoint(name, value, "zarr.codecs").load()
        assert issubclass(codec, zarr.abc.codec.Codec), (name, codec)

    monkeypatch.chdir(codec_room)
    snippet = find("docs/format.md", "import zarr").text.replace("trials/T/", "trials/synth-0000-0000/")
    names: dict[str, object] = {"i": 5}
    exec_snippet(snippet, "docs/format.md", names)
    with uwlpd.open_dataset("ds.zarr") as ds:
        np.testing.assert_array_equal(names["frame"], ds.trials["synth-0000-0000"].color[5])


def _same_keys(shown: Any, real: Any, where: str) -> None:
    """Every key the example shows is in the real record, with a value of the same kind."""
    if isinstance(shown, dict):
        assert isinstance(real, dict), where
        for key, value in shown.items():
            assert key in real, f"{where}.{key} missing: {sorted(real)[:10]}"
            _same_keys(value, real[key], f"{where}.{key}")
    elif isinstance(shown, list):
        assert isinstance(real, list) and len(real) == len(shown), (where, real)
        for a, b in zip(shown, real, strict=True):
            _same_keys(a, b, where)
    else:
        assert type(real) is type(shown), (where, shown, real)


@runs(("docs/format.md", '{"record_version": 1'))
def test_a_commit_record_has_the_shape_shown(demo_dataset: str) -> None:
    shown = json.loads(find("docs/format.md", '{"record_version": 1').text)
    meta = json.loads((Path(demo_dataset) / "trials" / "synth-0000-0000" / "zarr.json").read_text())
    record = meta["attributes"]["uwlpd_commit"]
    _same_keys({k: v for k, v in shown.items() if k != "files"}, record, "uwlpd_commit")
    assert record["checksum"] == shown["checksum"] and record["record_version"] == 1
    assert "color/zarr.json" in record["files"] and "color/c/0/0/0/0" in record["files"]
    assert all(isinstance(size, int) and isinstance(crc, int) for size, crc in record["files"].values())
