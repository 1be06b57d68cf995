"""Color codecs: specs, JPEG / JPEG XL color that uwlpd, plain zarr and OpenCV decode alike, HDF5's refusal."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import zarr
from click.testing import CliRunner

import uwlpd
from uwlpd.cli.main import cli
from uwlpd.errors import ColorCodecError, CorruptDataError, UwlpdError
from uwlpd.meta.color_codec import ColorCodec, parse_color_codec
from uwlpd.store.convert import convert_dataset
from uwlpd.store.validate import validate_dataset
from uwlpd.store.writer import DatasetWriter

from ..conftest import make_robot

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(("text", "codec"), [
    ("lossless", ColorCodec("lossless")), (" JPEG ", ColorCodec("jpeg", 95)), ("jpeg:90", ColorCodec("jpeg", 90)),
    ("jpegxl", ColorCodec("jpegxl", 90)), ("jpegxl:lossless", ColorCodec("jpegxl", 100)),
    ("jpegxl:80", ColorCodec("jpegxl", 80)), ("video", ColorCodec("video", 30)), ("video:0", ColorCodec("video", 0)),
])
def test_specs_parse_and_print_back(text: str, codec: ColorCodec) -> None:
    assert parse_color_codec(text) == codec
    assert parse_color_codec(str(codec)) == codec
    assert codec.lossy == (codec.kind in ("jpeg", "video") or codec.quality == 80 or codec == ColorCodec("jpegxl", 90))


@pytest.mark.parametrize(("text", "message"), [
    ("png", "unknown kind 'png'"), ("jpeg:0", "quality 0 is outside 1-100"), ("jpeg:high", "not a whole number"),
    ("video:64", "CRF 64 is outside 0-63"), ("lossless:5", "unknown kind"), ("jpegxl:lossy", "not a whole number"),
])
def test_bad_specs_say_what_is_wrong(text: str, message: str) -> None:
    with pytest.raises(ColorCodecError, match=message) as info:
        parse_color_codec(text)
    assert isinstance(info.value, ValueError) and isinstance(info.value, UwlpdError)


def camera_like(frames: int, height: int = 48, width: int = 64, seed: int = 0) -> np.ndarray:
    """Smooth moving color with a little sensor noise (what JPEG is made for)."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    out = np.empty((frames, height, width, 3), np.uint8)
    for t in range(frames):
        base = np.stack([128 + 90 * np.sin((x + 3 * t) / 9), 128 + 80 * np.cos(y / 7), 100 + x + y / 2], axis=-1)
        out[t] = np.clip(base + rng.normal(0, 2, base.shape), 0, 255).astype(np.uint8)
    return out


def write(path: Path, codec: str, frames: int = 35) -> tuple[dict[str, np.ndarray], Path]:
    meta, arrays = make_robot("r0", frames=frames)
    arrays["color"] = camera_like(frames)
    arrays["depth"] = np.zeros((frames, 48, 64), np.uint16) + 700
    for name in ("thermal", "labels/liquid", "labels/valid"):
        arrays[name] = np.resize(arrays[name], (frames, 48, 64)).astype(arrays[name].dtype)
    with DatasetWriter.create(path, {"name": "codecs"}, color_codec=codec) as w:
        w.add_trial(meta, arrays)
    return arrays, path / "trials" / "r0" / "color"


def stored_bytes(array_dir: Path) -> int:
    return sum(f.stat().st_size for f in (array_dir / "c").rglob("*") if f.is_file())


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    return float(cv2.PSNR(np.ascontiguousarray(a), np.ascontiguousarray(b)))


def stored_chunk(array_dir: Path, frame: int, shard_frames: int = 32) -> bytes:
    """The stored bytes of one frame's chunk, found through the shard's index (crc32c cut off)."""
    shard = (array_dir / "c" / str(frame // shard_frames) / "0" / "0" / "0").read_bytes()
    index = np.frombuffer(shard[-(16 * shard_frames + 4):-4], "<u8").reshape(-1, 2)
    offset, nbytes = (int(v) for v in index[frame % shard_frames])
    return shard[offset:offset + nbytes - 4]


def test_jpeg_color_reads_the_same_through_uwlpd_zarr_and_opencv(tmp_path: Path) -> None:
    arrays, color_dir = write(tmp_path / "ds.zarr", "jpeg:90")
    with uwlpd.open_dataset(tmp_path / "ds.zarr") as ds:
        trial = ds.trial("r0")
        assert trial.color.handle.direct and ds.color_codec == ColorCodec("jpeg", 90)  # type: ignore[attr-defined]
        frames = trial.color[:]
        single = trial.color[33]
        assert trial.color.attrs["color_codec"] == "jpeg:90"
        np.testing.assert_array_equal(trial.labels.liquid[:], arrays["labels/liquid"])
        np.testing.assert_array_equal(trial.depth[:], arrays["depth"])
    assert not np.array_equal(frames, arrays["color"])  # lossy ...
    assert min(psnr(f, g) for f, g in zip(frames, arrays["color"], strict=True)) > 33  # ... but close
    np.testing.assert_array_equal(single, frames[33])
    plain = zarr.open_array(color_dir, mode="r")
    assert plain.metadata.to_dict()["codecs"][0]["configuration"]["codecs"][0] == {
        "name": "uwlpd.jpeg", "configuration": {"quality": 90}}
    np.testing.assert_array_equal(plain[:], frames)
    jpeg = stored_chunk(color_dir, 33)
    assert jpeg[:2] == b"\xff\xd8"  # a standard JPEG file per frame
    decoded = cv2.cvtColor(cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    assert np.abs(decoded.astype(int) - frames[33]).max() <= 1  # OpenCV's own libjpeg agrees
    assert validate_dataset(str(tmp_path / "ds.zarr")).ok


def test_plain_zarr_with_the_documented_import_decodes_the_frame(tmp_path: Path) -> None:
    """A fresh interpreter that imports only zarr and uwlpd.store.color_codecs (docs/format.md)."""
    _, color_dir = write(tmp_path / "ds.zarr", "jpeg:95")
    out = tmp_path / "frame.npy"
    code = ("import numpy, zarr, uwlpd.store.color_codecs; "
            f"numpy.save({str(out)!r}, zarr.open_array({str(color_dir)!r}, mode='r')[7])")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO, env={"PYTHONPATH": str(REPO)})
    with uwlpd.open_dataset(tmp_path / "ds.zarr") as ds:
        np.testing.assert_array_equal(np.load(out), ds.trial("r0").color[7])


def test_jpegxl_lossless_is_exact_and_smaller_than_raw(tmp_path: Path) -> None:
    arrays, color_dir = write(tmp_path / "ds.zarr", "jpegxl:lossless")
    with uwlpd.open_dataset(tmp_path / "ds.zarr") as ds:
        np.testing.assert_array_equal(ds.trial("r0").color[:], arrays["color"])
    np.testing.assert_array_equal(zarr.open_array(color_dir, mode="r")[:], arrays["color"])
    _, blosc_dir = write(tmp_path / "blosc.zarr", "lossless")
    assert stored_bytes(color_dir) * 1.4 < stored_bytes(blosc_dir) <= arrays["color"].nbytes + 4096
    import imagecodecs

    np.testing.assert_array_equal(imagecodecs.jpegxl_decode(stored_chunk(color_dir, 3)), arrays["color"][3])


def test_jpegxl_lossy_is_close(tmp_path: Path) -> None:
    arrays, _ = write(tmp_path / "ds.zarr", "jpegxl:90", frames=3)
    with uwlpd.open_dataset(tmp_path / "ds.zarr") as ds:
        frames = ds.trial("r0").color[:]
    assert not np.array_equal(frames, arrays["color"])
    assert min(psnr(f, g) for f, g in zip(frames, arrays["color"], strict=True)) > 33


def _flip(path: Path, offset: int, mask: int) -> None:
    """XOR the byte at ``offset`` of the file with ``mask``."""
    data = bytearray(path.read_bytes())
    data[offset] ^= mask
    path.write_bytes(bytes(data))


def test_a_damaged_jpeg_frame_is_an_error_naming_the_shard(tmp_path: Path) -> None:
    _, color_dir = write(tmp_path / "ds.zarr", "jpeg:90")
    shard = color_dir / "c" / "0" / "0" / "0" / "0"
    _flip(shard, 600, 0xFF)
    with uwlpd.open_dataset(tmp_path / "ds.zarr") as ds, pytest.raises(CorruptDataError, match=str(shard)):
        ds.trial("r0").color[0]


def test_lossless_datasets_are_as_before(tmp_path: Path) -> None:
    _, color_dir = write(tmp_path / "ds.zarr", "lossless", frames=3)
    root = json.loads((tmp_path / "ds.zarr" / "zarr.json").read_text())["attributes"]
    assert "color_codec" not in root and root["uwlpd_format"] == "1.4"
    meta = json.loads((color_dir / "zarr.json").read_text())
    assert [c["name"] for c in meta["codecs"][0]["configuration"]["codecs"]] == ["bytes", "blosc", "crc32c"]
    assert "color_codec" not in meta["attributes"]


def test_hdf5_refuses_lossy_color_and_writes_nothing(tmp_path: Path) -> None:
    with pytest.raises(ColorCodecError, match="HDF5 datasets store color losslessly only"):
        DatasetWriter.create(tmp_path / "ds.h5", {"name": "x"}, color_codec="jpeg:90")
    assert list(tmp_path.iterdir()) == []


def test_video_is_not_a_store_codec(tmp_path: Path) -> None:
    with pytest.raises(ColorCodecError, match="point of comparison"):
        DatasetWriter.create(tmp_path / "ds.zarr", {"name": "x"}, color_codec="video:30")
    assert list(tmp_path.iterdir()) == []


def test_convert_re_encodes_color_and_copies_the_rest(tmp_path: Path) -> None:
    arrays, _ = write(tmp_path / "a.zarr", "lossless")
    result = CliRunner().invoke(cli, ["convert", str(tmp_path / "a.zarr"), str(tmp_path / "b.zarr"),
                                      "--color-codec", "jpeg:95"])
    assert result.exit_code == 0, result.output
    assert "color as jpeg:95" in result.stdout
    with uwlpd.open_dataset(tmp_path / "b.zarr") as ds:
        trial = ds.trial("r0")
        assert str(ds.color_codec) == "jpeg:95" and trial.color.attrs["color_codec"] == "jpeg:95"  # type: ignore[attr-defined]
        assert min(psnr(f, g) for f, g in zip(trial.color[:], arrays["color"], strict=True)) > 36
        for name in ("labels/liquid", "labels/valid", "depth", "thermal", "time_ns"):
            np.testing.assert_array_equal(trial[name][:], arrays[name])
    assert validate_dataset(str(tmp_path / "b.zarr")).ok
    back = tmp_path / "c.h5"  # HDF5 takes the decoded pixels losslessly by default
    convert_dataset(tmp_path / "b.zarr", back)
    with uwlpd.open_dataset(tmp_path / "b.zarr") as b, uwlpd.open_dataset(back) as c:
        np.testing.assert_array_equal(c.trial("r0").color[:], b.trial("r0").color[:])
        assert str(c.color_codec) == "lossless"  # type: ignore[attr-defined]
    refused = CliRunner().invoke(cli, ["convert", str(tmp_path / "a.zarr"), str(tmp_path / "d.h5"),
                                       "--color-codec", "jpeg"])
    assert refused.exit_code == 1 and "HDF5 datasets store color losslessly only" in refused.stderr
    assert not (tmp_path / "d.h5").exists()


def test_convert_keeps_lossy_frames_as_stored(tmp_path: Path) -> None:
    """Converting with the source's own lossy codec copies its JPEG frames, never decodes and encodes them again."""
    _, color_dir = write(tmp_path / "a.zarr", "jpeg:90")
    convert_dataset(tmp_path / "a.zarr", tmp_path / "b.zarr")
    copied = tmp_path / "b.zarr" / "trials" / "r0" / "color"
    shards = sorted(p.relative_to(color_dir) for p in (color_dir / "c").rglob("*") if p.is_file())
    assert len(shards) == 2
    for rel in shards:
        assert (copied / rel).read_bytes() == (color_dir / rel).read_bytes()
    assert validate_dataset(str(tmp_path / "b.zarr")).ok
    convert_dataset(tmp_path / "a.zarr", tmp_path / "c.zarr", color_codec="jpeg:95")  # another codec: encoded
    with uwlpd.open_dataset(tmp_path / "a.zarr") as a, uwlpd.open_dataset(tmp_path / "c.zarr") as c:
        assert str(c.color_codec) == "jpeg:95"
        assert not np.array_equal(a.trial("r0").color[:], c.trial("r0").color[:])


def test_convert_refuses_a_damaged_lossy_shard(tmp_path: Path) -> None:
    _, color_dir = write(tmp_path / "a.zarr", "jpeg:90")
    shard = color_dir / "c" / "1" / "0" / "0" / "0"
    _flip(shard, 10, 0x01)
    with pytest.raises(UwlpdError, match=r"shard .*c/1/0/0/0 is damaged"):
        convert_dataset(tmp_path / "a.zarr", tmp_path / "b.zarr")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.zarr"]


def test_the_declared_entry_points_let_plain_zarr_decode_without_any_import(tmp_path: Path) -> None:
    """pyproject's ``zarr.codecs`` entry points, installed as an installed uwlpd would have them, load the codecs."""
    import tomllib

    declared = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["entry-points"]["zarr.codecs"]
    assert set(declared) == {"uwlpd.jpeg", "uwlpd.jpegxl"}
    site = tmp_path / "site" / "uwlpd_entry_points-0.dist-info"
    site.mkdir(parents=True)
    (site / "METADATA").write_text("Metadata-Version: 2.1\nName: uwlpd-entry-points\nVersion: 0\n")
    (site / "entry_points.txt").write_text("[zarr.codecs]\n" + "".join(f"{k} = {v}\n" for k, v in declared.items()))
    _, color_dir = write(tmp_path / "ds.zarr", "jpeg:90")
    out = tmp_path / "frame.npy"
    code = ("import sys, numpy, zarr; "
            f"numpy.save({str(out)!r}, zarr.open_array({str(color_dir)!r}, mode='r')[3]); "
            "assert 'uwlpd.store.color_codecs' in sys.modules")  # loaded by zarr, through the entry point
    env = {"PYTHONPATH": f"{tmp_path / 'site'}:{REPO}"}
    subprocess.run([sys.executable, "-c", code], check=True, cwd=tmp_path, env=env)
    with uwlpd.open_dataset(tmp_path / "ds.zarr") as ds:
        np.testing.assert_array_equal(np.load(out), ds.trial("r0").color[3])
