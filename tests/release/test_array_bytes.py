"""``uwlpd release build`` reports bytes per array kind: stored against raw, for Zarr and HDF5."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import uwlpd
from uwlpd.cli.main import cli
from uwlpd.release import build_release
from uwlpd.release.array_bytes import array_kind, bytes_per_kind
from uwlpd.store.convert import convert_dataset

from ..conftest import make_robot
from ..store.test_color_codecs import camera_like


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    """Two robot trials of 10 camera-like 96x128 frames (large enough that data outweighs metadata)."""
    path = tmp_path / "ds.zarr"
    with uwlpd.create_dataset(path, {"name": "uwlpd-test"}) as writer:
        for i in range(2):
            meta, arrays = make_robot(f"r{i}", seed=i, frames=10)
            arrays = {n: np.resize(a, (10, 96, 128, *a.shape[3:])) if a.ndim > 1 else a for n, a in arrays.items()}
            arrays["color"] = camera_like(10, 96, 128, seed=i)
            writer.add_trial(meta, arrays)
    return path


def test_kinds_of_names() -> None:
    assert [array_kind(n) for n in ("color", "labels/liquid", "cache/flow", "time_ns", "points_color")] == [
        "color", "labels", "cache", "time_ns", "other"]


@pytest.mark.parametrize("fmt", ["zarr", "hdf5"])
def test_kinds_add_up_to_the_store(tmp_path: Path, dataset: Path, fmt: str) -> None:
    source = dataset if fmt == "zarr" else tmp_path / "ds.h5"
    if fmt == "hdf5":
        convert_dataset(dataset, source)
    manifest = build_release(source, tmp_path / "rel", "1.0.0")
    kinds = bytes_per_kind(tmp_path / "rel", manifest)
    store_bytes = sum(e.size for rel, e in manifest.files.items() if rel.startswith(f"{manifest.store}"))
    assert sum(k.stored for k in kinds.values()) == store_bytes
    with uwlpd.open_dataset(dataset) as ds:
        for kind, names in (("color", ["color"]), ("labels", ["labels/liquid", "labels/valid", "labels/liquid_all",
                                                                "labels/objects"])):
            raw = sum(ds.trial(t)[n][:].nbytes for t in ds.trial_ids for n in names if n in ds.trial(t).arrays)
            assert kinds[kind].raw == raw
    assert 0 < kinds["labels"].stored < kinds["labels"].raw and kinds["color"].stored > 0


def test_cli_shows_what_the_color_codec_buys(tmp_path: Path, dataset: Path) -> None:
    lossy = tmp_path / "jpeg.zarr"
    convert_dataset(dataset, lossy, color_codec="jpeg:90")
    runner = CliRunner()
    ratios = {}
    for name, path in (("lossless", dataset), ("jpeg", lossy)):
        result = runner.invoke(cli, ["release", "build", str(path), "--version", "1.0.0", "-o", str(tmp_path / name)])
        assert result.exit_code == 0, result.output
        line = next(x for x in result.stdout.splitlines() if x.strip().startswith("color"))
        match = re.search(r"\((\d+\.\d)x\)", line)
        assert match is not None and ("jpeg:90" in line) == (name == "jpeg")
        ratios[name] = float(match.group(1))
        assert "bytes by array kind" in result.stdout and re.search(r"^\s+labels\s", result.stdout, re.M)
    assert ratios["jpeg"] > ratios["lossless"] and np.isfinite(ratios["jpeg"])
