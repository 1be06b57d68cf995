"""Ingest with a color codec: labels never depend on it; the dataset's codec is kept and checked."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

import uwlpd
from uwlpd.cli.main import cli
from uwlpd.errors import ColorCodecError
from uwlpd.ingest.batch import IngestOptions, ingest
from uwlpd.meta.color_codec import parse_color_codec


def test_labels_are_byte_equal_across_codecs(recordings: list[Path], calibration: Path, tmp_path: Path) -> None:
    paths = [str(p) for p in recordings[:2]]
    ingest(paths, str(calibration), str(tmp_path / "lossless.zarr"))
    ingest(paths, str(calibration), str(tmp_path / "jpeg.zarr"),
           IngestOptions(color_codec=parse_color_codec("jpeg:90"), workers=2))
    with uwlpd.open_dataset(tmp_path / "lossless.zarr") as a, uwlpd.open_dataset(tmp_path / "jpeg.zarr") as b:
        assert a.trial_ids == b.trial_ids and str(b.color_codec) == "jpeg:90"
        for tid in a.trial_ids:
            ta, tb = a.trial(tid), b.trial(tid)
            assert ta["labels/liquid"][:].any()
            for name in ("labels/liquid", "labels/valid", "depth", "thermal", "time_ns"):
                assert ta[name][:].tobytes() == tb[name][:].tobytes(), name
            assert not np.array_equal(ta.color[:], tb.color[:])
            assert cv2.PSNR(ta.color[:], tb.color[:]) > 30
            assert tb.meta.provenance is not None and tb.meta.provenance.color_codec == "jpeg:90"
            assert ta.meta.provenance is not None and ta.meta.provenance.color_codec is None


def test_an_existing_dataset_keeps_its_codec(recordings: list[Path], calibration: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds.zarr"
    ingest([str(recordings[0])], str(calibration), str(out), IngestOptions(color_codec=parse_color_codec("jpeg")))
    ingest([str(recordings[1])], str(calibration), str(out))  # no codec named: the dataset's own
    with uwlpd.open_dataset(out) as ds:
        assert len(ds.trial_ids) == 2
        assert {ds.trial(t).color.attrs["color_codec"] for t in ds.trial_ids} == {"jpeg:95"}
    with pytest.raises(ColorCodecError, match=r"stores color as jpeg:95, not lossless.*uwlpd convert"):
        ingest([str(recordings[2])], str(calibration), str(out),
               IngestOptions(color_codec=parse_color_codec("lossless")))


def test_cli_codec_option(recordings: list[Path], calibration: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    base = ["ingest", str(recordings[0]), "--calibration", str(calibration)]
    done = runner.invoke(cli, [*base, "-o", str(tmp_path / "a.zarr"), "--color-codec", "jpegxl:lossless"])
    assert done.exit_code == 0, done.output
    with uwlpd.open_dataset(tmp_path / "a.zarr") as ds:
        assert str(ds.color_codec) == "jpegxl:lossless"
    info = runner.invoke(cli, ["info", str(tmp_path / "a.zarr")])
    assert "color codec:  jpegxl:lossless" in info.stdout
    for codec, message in (("jpeg:101", "quality 101 is outside 1-100"), ("webp", "unknown kind 'webp'")):
        bad = runner.invoke(cli, [*base, "-o", str(tmp_path / "b.zarr"), "--color-codec", codec])
        assert bad.exit_code == 1 and message in bad.stderr and "Traceback" not in bad.output
    h5 = runner.invoke(cli, [*base, "-o", str(tmp_path / "c.h5"), "--color-codec", "jpeg:90"])
    assert h5.exit_code == 1 and "HDF5 datasets store color losslessly only" in h5.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.zarr"]
