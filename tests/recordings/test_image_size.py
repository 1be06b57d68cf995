"""The decoded-size limit: header sizes of every codec, refusal before decoding, the PNG bomb."""

from __future__ import annotations

import struct
import subprocess
import sys
import textwrap
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from tests.recordings import COLOR_TOPIC, T0_NS, compressed, default_streams, stamps, write_mcap
from uwlpd.errors import ImageTooLargeError, UnsupportedEncodingError
from uwlpd.recordings import open_recording
from uwlpd.recordings.compressed import DEFAULT_MAX_IMAGE_PIXELS
from uwlpd.recordings.image_size import declared_size


def _encoded(codec: str, pixels: np.ndarray, **options: object) -> bytes:
    import imagecodecs

    if codec in ("png", "tiff", "bmp", "jpeg"):
        ok, buf = cv2.imencode(f".{codec}", pixels)
        assert ok
        return buf.tobytes()
    name = {"jpeg2000": "jpeg2k"}.get(codec, codec)
    return bytes(getattr(imagecodecs, f"{name}_encode")(pixels, **options))


SIZES = [(37, 23), (1, 1), (64, 48), (200, 8), (130, 260)]
"""(width, height): odd sizes, one pixel, JPEG XL's 4:3 ratio and multiple-of-8 forms, wide and tall."""


@pytest.mark.parametrize("size", SIZES, ids=[f"{w}x{h}" for w, h in SIZES])
@pytest.mark.parametrize(("codec", "channels", "options"), [
    ("png", 3, {}), ("png", 1, {}), ("jpeg", 3, {}), ("tiff", 3, {}), ("tiff", 1, {}), ("bmp", 3, {}),
    ("webp", 3, {"lossless": True}), ("webp", 3, {"level": 80}), ("webp", 4, {"level": 80}),
    ("qoi", 3, {}), ("avif", 3, {"level": 90}), ("jpegxl", 3, {"lossless": True}), ("jpegxl", 1, {}),
    ("jpeg2000", 3, {"level": 0}),
], ids=lambda v: str(v) if not isinstance(v, dict) else "-".join(f"{k}{x}" for k, x in v.items()) or "default")
def test_declared_size_is_the_encoded_size(codec: str, channels: int, options: dict[str, object],
                                           size: tuple[int, int]) -> None:
    width, height = size
    rng = np.random.default_rng(width * 1000 + height)
    shape = (height, width) if channels == 1 else (height, width, channels)
    data = _encoded(codec, rng.integers(0, 256, shape, dtype=np.uint8), **options)
    assert declared_size(data, codec) == (width, height)


def test_jpeg_size_is_found_behind_large_metadata() -> None:
    """The SOF marker after a 60 KiB APP1 segment (EXIF with a thumbnail) and a comment."""
    plain = _encoded("jpeg", np.zeros((9, 17, 3), np.uint8))
    app1 = b"\xff\xe1" + struct.pack(">H", 60_002) + bytes(60_000)
    comment = b"\xff\xfe" + struct.pack(">H", 7) + b"hello"
    assert declared_size(plain[:2] + app1 + comment + plain[2:], "jpeg") == (17, 9)


@pytest.mark.parametrize(("codec", "data"), [
    ("png", b"\x89PNG\r\n\x1a\n"), ("png", b"\x89PNG\r\n\x1a\n" + bytes(16)), ("jpeg", b"\xff\xd8\xff\xda"),
    ("tiff", b"II*\x00" + bytes(4)), ("webp", b"RIFF\x00\x00\x00\x00WEBPVP8 "), ("qoi", b"qoif"),
    ("jpeg2000", b"\x00\x00\x00\x0cjP  "), ("jpegxl", b"\xff\x0a"), ("avif", b"\x00\x00\x00\x08ftyp"),
    ("h264", b"\x00\x00\x00\x01"),
])
def test_a_header_without_a_size_is_none(codec: str, data: bytes) -> None:
    assert declared_size(data, codec) is None


def _png_header(width: int, height: int) -> bytes:
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)  # 8-bit gray
    return b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + b"IHDR" + ihdr + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))


def bomb_png(side: int) -> bytes:
    """A valid 8-bit gray PNG of ``side`` x ``side`` zeros, compressed row by row (never held whole)."""
    deflate = zlib.compressobj(9)
    row = bytes(side + 1)  # filter byte 0, then the pixels
    body = b"".join(deflate.compress(row) for _ in range(side)) + deflate.flush()
    idat = struct.pack(">I", len(body)) + b"IDAT" + body + struct.pack(">I", zlib.crc32(b"IDAT" + body))
    iend = struct.pack(">I", 0) + b"IEND" + struct.pack(">I", zlib.crc32(b"IEND"))
    return _png_header(side, side) + idat + iend


def test_an_image_over_the_limit_is_refused_before_decoding(tmp_path: Path) -> None:
    """A header declaring 5000x4000 over a body of 12 bytes: the size alone refuses it."""
    fake = _png_header(5000, 4000) + b"not a png body"
    path = write_mcap(tmp_path / "x.mcap", [compressed(COLOR_TOPIC, T0_NS, "png", fake),
                                            *default_streams(("depth", "thermal"))])
    with pytest.raises(ImageTooLargeError, match=r"x\.mcap topic /camera/color/image_raw: a png image of 5000x4000 "
                                                 r"\(20,000,000 pixels\) is larger than the decoded-size limit of "
                                                 r"16,777,216 pixels.*--max-image-pixels"):
        open_recording(path)
    with pytest.raises(UnsupportedEncodingError, match="cannot decode"):  # raised: decoded, and it is no PNG
        open_recording(path, max_image_pixels=20_000_000)


def test_the_limit_is_inclusive_and_can_be_lowered(tmp_path: Path) -> None:
    rgb = np.arange(4 * 5 * 3, dtype=np.uint8).reshape(4, 5, 3)
    data = _encoded("png", np.ascontiguousarray(rgb[..., ::-1]))
    path = write_mcap(tmp_path / "x.mcap", [compressed(COLOR_TOPIC, t, "png", data) for t in stamps(2)]
                      + default_streams(("depth", "thermal")))
    np.testing.assert_array_equal(open_recording(path, max_image_pixels=20).color.frames[1], rgb)
    with pytest.raises(ImageTooLargeError, match=r"5x4 \(20 pixels\).*limit of 19 pixels"):
        open_recording(path, max_image_pixels=19)


def test_the_default_is_4096_squared() -> None:
    assert DEFAULT_MAX_IMAGE_PIXELS == 4096 * 4096


def test_a_folder_capture_image_over_the_limit(tmp_path: Path) -> None:
    capture = tmp_path / "cap"
    (capture / "color").mkdir(parents=True)
    cv2.imwrite(str(capture / "color" / "0.png"), np.zeros((30, 40, 3), np.uint8))
    (capture / "timestamps.csv").write_text("stream,index,stamp_ns,path\ncolor,0,1,color/0.png\n")
    assert open_recording(capture).color.frames.shape == (1, 30, 40, 3)
    with pytest.raises(ImageTooLargeError, match=r"0\.png: a png image of 40x30 \(1,200 pixels\)"):
        open_recording(capture, max_image_pixels=1000)


def test_the_cli_option_raises_the_limit(tmp_path: Path) -> None:
    from uwlpd.cli.main import cli

    result = CliRunner().invoke(cli, ["ingest", "--help"])
    assert "--max-image-pixels" in result.output and str(DEFAULT_MAX_IMAGE_PIXELS) in result.output
    calibrate = CliRunner().invoke(cli, ["calibrate", "--help"])
    assert "--max-image-pixels" in calibrate.output
    bad = CliRunner().invoke(cli, ["ingest", str(tmp_path), "--calibration", __file__, "-o", "x.zarr",
                                   "--max-image-pixels", "0"])
    assert bad.exit_code == 2 and "--max-image-pixels" in bad.output


BOMB_FRAMES = 30
BOMB_SIDE = 12_000
MEMORY_LIMIT = 1 << 30
"""Address-space limit of the child reading the bomb, bytes: its imports take ~0.5 GiB, one
decoded 12000x12000 frame 0.14 GiB as gray and 0.43 GiB as RGB, all 30 frames 13 GiB."""

_READ_UNDER_LIMIT = textwrap.dedent("""
    import resource, sys
    resource.setrlimit(resource.RLIMIT_AS, ({limit}, {limit}))
    from uwlpd.errors import UwlpdError
    from uwlpd.recordings import open_recording
    try:
        open_recording(sys.argv[1], max_image_pixels=int(sys.argv[2]))
    except UwlpdError as exc:
        print("refused:", type(exc).__name__, exc)
        sys.exit(3)
    except MemoryError:
        print("out of memory")
        sys.exit(4)
    peak = open("/proc/self/status").read().split("VmPeak:")[1].split()[0]
    print("read, peak", peak, "kB")
""")


@pytest.fixture(scope="module")
def png_bomb(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The recording of the issue: 30 CompressedImage frames of a 12000x12000 PNG (~140 kB each,
    4.2 MB of payload; the MCAP's zstd chunks shrink the repeated frame further)."""
    frame = bomb_png(BOMB_SIDE)
    assert 100_000 < len(frame) < 200_000
    messages = [compressed(COLOR_TOPIC, t, "png", frame) for t in stamps(BOMB_FRAMES)]
    return write_mcap(tmp_path_factory.mktemp("bomb") / "bomb.mcap", messages + default_streams(("depth", "thermal")))


def _read_in_child(path: Path, max_pixels: int) -> subprocess.CompletedProcess[str]:
    code = _READ_UNDER_LIMIT.format(limit=MEMORY_LIMIT)
    return subprocess.run([sys.executable, "-c", code, str(path), str(max_pixels)], capture_output=True, text=True,
                          timeout=300, cwd=Path(__file__).resolve().parents[2])


def test_the_png_bomb_fails_clearly_in_bounded_memory(png_bomb: Path) -> None:
    result = _read_in_child(png_bomb, DEFAULT_MAX_IMAGE_PIXELS)
    assert result.returncode == 3, result.stdout + result.stderr
    assert "refused: ImageTooLargeError" in result.stdout
    assert "a png image of 12000x12000 (144,000,000 pixels) is larger than the decoded-size limit" in result.stdout
    assert "Traceback" not in result.stderr


def test_without_the_limit_the_bomb_does_not_fit_that_memory(png_bomb: Path) -> None:
    """The control: the same child with the limit raised past the bomb runs out of memory, so
    the bound above is the size check's doing, not a roomy limit."""
    result = _read_in_child(png_bomb, BOMB_SIDE * BOMB_SIDE)
    assert result.returncode != 0 and "read, peak" not in result.stdout, result.stdout + result.stderr
