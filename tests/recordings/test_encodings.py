"""Image encodings in hand-built MCAPs decode to the dataset's dtypes and units.

Color becomes (H, W, 3) uint8 RGB, depth (H, W) uint16 mm, thermal (h, w) uint16 counts. The
expected values are small enough to work out by hand.
"""

from __future__ import annotations

import re
import struct
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.recordings import (
    COLOR_TOPIC,
    DEPTH_TOPIC,
    PERIOD_NS,
    T0_NS,
    THERMAL_TOPIC,
    Message,
    color_frames,
    compressed,
    default_streams,
    depth_frames,
    image,
    stamps,
    thermal_frames,
    write_mcap,
)
from uwlpd.errors import MissingStreamError, RecordingError, StreamShapeError, UnsupportedEncodingError
from uwlpd.recordings import Recording, open_recording
from uwlpd.recordings.images import convert, raw_image, role_of_encoding, role_of_format


def _open(tmp_path: Path, messages: list[Message], **overrides: str) -> Recording:
    return open_recording(write_mcap(tmp_path / "hand.mcap", messages), **overrides)


def _png(pixels: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", pixels)
    assert ok
    return buf.tobytes()


# --- raw color ---------------------------------------------------------------------------


def test_plain_streams_decode_to_their_inputs(tmp_path: Path) -> None:
    rec = _open(tmp_path, default_streams())
    assert rec.format == "mcap"
    assert rec.color.frames.dtype == np.uint8 and rec.color.frames.shape == (2, 2, 3, 3)
    assert rec.depth.frames.dtype == np.uint16 and rec.depth.frames.shape == (2, 2, 3)
    assert rec.thermal.frames.dtype == np.uint16 and rec.thermal.frames.shape == (2, 2, 4)
    np.testing.assert_array_equal(rec.color.frames, color_frames())
    np.testing.assert_array_equal(rec.depth.frames, depth_frames())
    np.testing.assert_array_equal(rec.thermal.frames, thermal_frames())
    assert rec.color.stamps_ns.dtype == np.int64
    assert rec.color.stamps_ns.tolist() == [T0_NS, T0_NS + PERIOD_NS]
    assert rec.depth.stamps_ns.tolist() == [T0_NS + 1_000_000, T0_NS + 1_000_000 + PERIOD_NS]
    assert rec.thermal.stamps_ns.tolist() == [T0_NS + 11_000_000, T0_NS + 11_000_000 + PERIOD_NS]
    assert {r: s.encoding for r, s in rec.streams.items()} == {
        "color": "rgb8",
        "depth": "16UC1",
        "thermal": "mono16",
    }
    assert {r: s.topic for r, s in rec.streams.items()} == {
        "color": COLOR_TOPIC,
        "depth": DEPTH_TOPIC,
        "thermal": THERMAL_TOPIC,
    }


@pytest.mark.parametrize(
    ("encoding", "payload", "expected"),
    [
        ("rgb8", [10, 20, 30, 40, 50, 60], [[10, 20, 30], [40, 50, 60]]),
        ("bgr8", [10, 20, 30, 40, 50, 60], [[30, 20, 10], [60, 50, 40]]),
        ("rgba8", [10, 20, 30, 255, 40, 50, 60, 128], [[10, 20, 30], [40, 50, 60]]),
        ("bgra8", [10, 20, 30, 255, 40, 50, 60, 128], [[30, 20, 10], [60, 50, 40]]),
        ("mono8", [7, 200], [[7, 7, 7], [200, 200, 200]]),
    ],
)
def test_color_encodings_become_rgb(
    tmp_path: Path, encoding: str, payload: list[int], expected: list
) -> None:
    """A 1x2 color image in each encoding: channels swapped to RGB, alpha dropped, gray repeated."""
    pixels = np.zeros((1, 2), np.uint8)  # only its shape is used
    msg = image(COLOR_TOPIC, T0_NS, pixels, encoding, step=len(payload), payload=bytes(payload))
    rec = _open(tmp_path, [msg, *default_streams(("depth", "thermal"))])
    assert rec.color.encoding == encoding
    assert rec.color.frames.dtype == np.uint8 and rec.color.frames.shape == (1, 1, 2, 3)
    assert rec.color.frames[0].tolist() == [expected]


# --- depth and thermal -------------------------------------------------------------------


def test_32fc1_metres_become_millimetres(tmp_path: Path) -> None:
    """NaN, +-inf, negative and zero → 0; rounding to the nearest mm; beyond 65.535 m saturates."""
    metres = np.array(
        [[1.2344, 0.9996, np.nan, np.inf], [-np.inf, -0.5, 0.0016, 0.0], [70.0, 0.001, 12.3456, 3.0]],
        np.float32,
    )
    msg = image(DEPTH_TOPIC, T0_NS, metres, "32FC1")
    rec = _open(tmp_path, [msg, *default_streams(("color", "thermal"))])
    assert rec.depth.encoding == "32FC1"
    assert rec.depth.frames.dtype == np.uint16
    assert rec.depth.frames[0].tolist() == [[1234, 1000, 0, 0], [0, 0, 2, 0], [65535, 1, 12346, 3000]]


def test_big_endian_32fc1(tmp_path: Path) -> None:
    metres = np.array([[1.5, 0.25]], ">f4")
    msg = image(DEPTH_TOPIC, T0_NS, metres, "32FC1", bigendian=True)
    rec = _open(tmp_path, [msg, *default_streams(("color", "thermal"))])
    assert rec.depth.frames[0].tolist() == [[1500, 250]]


def test_big_endian_mono16_and_16uc1(tmp_path: Path) -> None:
    """``is_bigendian=1``: bytes 01 02 are 258, not 513 (the little-endian reading)."""
    shape = np.zeros((1, 2), np.uint16)
    thermal = image(THERMAL_TOPIC, T0_NS, shape, "mono16", bigendian=True, payload=b"\x01\x02\xff\xfe")
    depth = image(DEPTH_TOPIC, T0_NS, shape, "16UC1", bigendian=True, payload=b"\x03\xe8\x00\x01")
    rec = _open(tmp_path, [thermal, depth, *default_streams(("color",))])
    assert rec.thermal.frames[0].tolist() == [[258, 65534]]
    assert rec.depth.frames[0].tolist() == [[1000, 1]]
    for stream in (rec.thermal, rec.depth):
        assert stream.frames.dtype == np.dtype(np.uint16)  # native order, not >u2


def test_little_endian_16uc1_is_read_as_is(tmp_path: Path) -> None:
    shape = np.zeros((1, 2), np.uint16)
    depth = image(DEPTH_TOPIC, T0_NS, shape, "16UC1", payload=b"\xe8\x03\x01\x00")
    rec = _open(tmp_path, [depth, *default_streams(("color", "thermal"))])
    assert rec.depth.frames[0].tolist() == [[1000, 1]]


def test_row_step_padding_is_dropped(tmp_path: Path) -> None:
    """Rows longer than width * channels * itemsize: the padding bytes (0xEE) never show."""
    rgb = color_frames(1)[0]  # (2, 3, 3)
    rgb_rows = np.full((2, 12), 0xEE, np.uint8)
    rgb_rows[:, :9] = rgb.reshape(2, 9)
    depth = depth_frames(1)[0]  # (2, 3) uint16: 6 bytes a row
    depth_rows = np.full((2, 8), 0xEE, np.uint8)
    depth_rows[:, :6] = depth.view(np.uint8).reshape(2, 6)
    thermal = thermal_frames(1)[0]  # (2, 4) uint16: 8 bytes a row
    thermal_rows = np.full((2, 14), 0xEE, np.uint8)
    thermal_rows[:, :8] = thermal.view(np.uint8).reshape(2, 8)
    msgs = [
        image(COLOR_TOPIC, T0_NS, rgb, "rgb8", step=12, payload=rgb_rows.tobytes()),
        image(DEPTH_TOPIC, T0_NS, depth, "16UC1", step=8, payload=depth_rows.tobytes()),
        image(THERMAL_TOPIC, T0_NS, thermal, "mono16", step=14, payload=thermal_rows.tobytes()),
    ]
    rec = _open(tmp_path, msgs)
    np.testing.assert_array_equal(rec.color.frames[0], rgb)
    np.testing.assert_array_equal(rec.depth.frames[0], depth)
    np.testing.assert_array_equal(rec.thermal.frames[0], thermal)


@pytest.mark.parametrize(("step", "nbytes"), [(6, 10), (4, 12)], ids=["payload-short", "step-short"])
def test_payload_too_small_for_its_size_is_an_error(tmp_path: Path, step: int, nbytes: int) -> None:
    """A 3x2 16UC1 image needs 12 bytes and step >= 6."""
    msg = image(DEPTH_TOPIC, T0_NS, np.zeros((2, 3), np.uint16), "16UC1", step=step, payload=bytes(nbytes))
    with pytest.raises(RecordingError, match=f"topic {DEPTH_TOPIC}.*16UC1 3x2"):
        _open(tmp_path, [msg, *default_streams(("color", "thermal"))])


def test_mono8_thermal_needs_the_override_and_widens_to_uint16(tmp_path: Path) -> None:
    """mono8 is a color encoding; a mono8 thermal camera is chosen with thermal_topic."""
    gray = np.array([[0, 128, 255]], np.uint8)
    msgs = [*default_streams(("color", "depth")), image("/lwir/image", T0_NS, gray, "mono8")]
    rec = _open(tmp_path, msgs)
    assert set(rec.streams) == {"color", "depth"} and rec.color.topic == COLOR_TOPIC
    with pytest.raises(
        MissingStreamError,
        match=re.escape(f"/lwir/image (Image mono8): a color stream by its encoding, but color is {COLOR_TOPIC}"),
    ):
        rec.thermal  # noqa: B018
    rec = open_recording(tmp_path / "hand.mcap", thermal_topic="/lwir/image")
    assert rec.thermal.frames.dtype == np.uint16
    assert rec.thermal.frames[0].tolist() == [[0, 128, 255]]


# --- unsupported -------------------------------------------------------------------------


def test_unsupported_encoding_chosen_by_override_names_the_topic(tmp_path: Path) -> None:
    yuv = image("/camera/yuv/image", T0_NS, np.zeros((2, 2), np.uint16), "yuv422")
    with pytest.raises(
        UnsupportedEncodingError, match=r"topic /camera/yuv/image: image encoding 'yuv422'.*rgb8"
    ):
        _open(tmp_path, [*default_streams(), yuv], color_topic="/camera/yuv/image")


def test_unsupported_encoding_is_not_a_candidate(tmp_path: Path) -> None:
    """An extra yuv422 topic is ignored; as the only color topic, the error lists it with its encoding."""
    yuv = image("/camera/yuv/image", T0_NS, np.zeros((2, 2), np.uint16), "yuv422")
    rec = _open(tmp_path, [*default_streams(), yuv])
    assert rec.color.topic == COLOR_TOPIC
    only = image(COLOR_TOPIC, T0_NS, np.zeros((2, 2), np.uint16), "yuv422")
    rec = _open(tmp_path, [only, *default_streams(("depth", "thermal"))])
    assert set(rec.streams) == {"depth", "thermal"}
    with pytest.raises(MissingStreamError, match=r"no color stream") as info:
        rec.color  # noqa: B018
    assert f"\n  - {COLOR_TOPIC} (Image yuv422): image encoding 'yuv422' is not supported; supported: rgb8" in str(
        info.value
    )


def test_undecodable_compressed_image_names_the_topic(tmp_path: Path) -> None:
    bad = compressed("/camera/color/compressed", T0_NS, "jpeg", b"not a jpeg at all")
    with pytest.raises(UnsupportedEncodingError, match=r"topic /camera/color/compressed: .*'jpeg'"):
        _open(tmp_path, [bad, *default_streams(("depth", "thermal"))])


# --- compressed --------------------------------------------------------------------------


@pytest.mark.parametrize("fmt", ["png", "rgb8; png compressed bgr8"])
def test_compressed_png_color(tmp_path: Path, fmt: str) -> None:
    """png holds BGR (OpenCV order); the stream comes out RGB, exactly."""
    rgb = color_frames(2)
    msgs = [
        compressed("/camera/color/compressed", t, fmt, _png(f[..., ::-1]))
        for t, f in zip(stamps(2), rgb, strict=True)
    ]
    rec = _open(tmp_path, [*msgs, *default_streams(("depth", "thermal"))])
    assert rec.color.topic == "/camera/color/compressed" and rec.color.encoding == fmt
    assert rec.color.frames.dtype == np.uint8
    np.testing.assert_array_equal(rec.color.frames, rgb)


def test_compressed_format_of_a_bgr8_source_is_still_rgb(tmp_path: Path) -> None:
    rgb = color_frames(1)[0]
    msg = compressed("/camera/color/compressed", T0_NS, "bgr8; png compressed bgr8", _png(rgb[..., ::-1]))
    rec = _open(tmp_path, [msg, *default_streams(("depth", "thermal"))])
    np.testing.assert_array_equal(rec.color.frames[0], rgb)


def test_compressed_jpeg_color(tmp_path: Path) -> None:
    """Lossy: equal to OpenCV's own decoding of the same bytes (to RGB), and close to the input."""
    yy, xx = np.mgrid[0:16, 0:24]
    rgb = np.stack([8 * xx, 12 * yy, 255 - 6 * xx], axis=-1).astype(np.uint8)
    ok, jpeg = cv2.imencode(".jpg", rgb[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 95])
    assert ok
    msg = compressed("/camera/color/compressed", T0_NS, "jpeg", jpeg.tobytes())
    rec = _open(tmp_path, [msg, *default_streams(("depth", "thermal"))])
    frame = rec.color.frames[0]
    assert frame.shape == (16, 24, 3) and frame.dtype == np.uint8
    np.testing.assert_array_equal(frame, cv2.imdecode(jpeg, cv2.IMREAD_COLOR)[..., ::-1])
    diff = np.abs(frame.astype(int) - rgb.astype(int))
    assert diff.mean() < 3 and diff.max() <= 16


def test_compressed_png_16bit_depth(tmp_path: Path) -> None:
    """'16UC1; png compressed' is depth by its format; a bare 'png' depth topic needs depth_topic."""
    depth = depth_frames(1)[0] * 10  # up to 6,000 mm
    auto = compressed("/camera/depth/compressed", T0_NS, "16UC1; png compressed", _png(depth))
    rec = _open(tmp_path, [auto, *default_streams(("color", "thermal"))])
    assert rec.depth.topic == "/camera/depth/compressed"
    assert rec.depth.frames.dtype == np.uint16
    np.testing.assert_array_equal(rec.depth.frames[0], depth)

    bare = compressed("/camera/depth/compressed", T0_NS, "png", _png(depth))
    rec = _open(tmp_path, [bare, *default_streams(("color", "thermal"))])
    with pytest.raises(
        MissingStreamError,
        match=re.escape("/camera/depth/compressed (CompressedImage 'png'): a color stream by its encoding, but color"),
    ):
        rec.depth  # noqa: B018
    rec = open_recording(tmp_path / "hand.mcap", depth_topic="/camera/depth/compressed")
    np.testing.assert_array_equal(rec.depth.frames[0], depth)


def test_compressed_depth_16uc1_skips_its_config_header(tmp_path: Path) -> None:
    depth = np.array([[0, 1, 65535], [500, 1000, 2000]], np.uint16)
    header = struct.pack("<iff", 0, 0.0, 0.0)  # compressed_depth_image_transport ConfigHeader, 12 bytes
    msg = compressed(
        "/camera/depth/compressedDepth", T0_NS, "16UC1; compressedDepth png", header + _png(depth)
    )
    rec = _open(tmp_path, [msg, *default_streams(("color", "thermal"))])
    assert rec.depth.topic == "/camera/depth/compressedDepth"
    assert rec.depth.frames[0].tolist() == depth.tolist()


def test_compressed_depth_32fc1_is_dequantised(tmp_path: Path) -> None:
    a, b = 100.0 * 101.0, 1.0 - 100.0 * 101.0 / 10.0  # image_transport defaults: quantization 100, max 10 m
    metres = np.array([[1.0, 2.0], [0.5, 0.0]])
    q = np.where(metres > 0, a / np.where(metres > 0, metres, 1) + b, 0).astype(np.uint16)
    assert q.tolist() == [[9091, 4041], [19191, 0]]
    msg = compressed(
        "/camera/depth/compressedDepth",
        T0_NS,
        "32FC1; compressedDepth png",
        struct.pack("<iff", 0, a, b) + _png(q),
    )
    rec = _open(tmp_path, [msg, *default_streams(("color", "thermal"))])
    assert rec.depth.frames[0].tolist() == [[1000, 2000], [500, 0]]


def test_compressed_mono16_png_is_thermal(tmp_path: Path) -> None:
    counts = thermal_frames(1)[0]
    msg = compressed("/thermal/compressed", T0_NS, "mono16; png compressed", _png(counts))
    rec = _open(tmp_path, [msg, *default_streams(("color", "depth"))])
    assert rec.thermal.topic == "/thermal/compressed"
    np.testing.assert_array_equal(rec.thermal.frames[0], counts)


def _encoded(codec: str, rgb: np.ndarray) -> bytes:
    """``rgb`` losslessly encoded with ``codec`` (OpenCV takes BGR, imagecodecs RGB)."""
    import imagecodecs

    if codec in ("png", "tiff", "bmp"):
        ok, buf = cv2.imencode(f".{codec}", np.ascontiguousarray(rgb[..., ::-1]))
        assert ok
        return buf.tobytes()
    options = {"webp": {"lossless": True}, "avif": {"level": 100}, "jpegxl": {"lossless": True},
               "jpeg2000": {"level": 0}, "qoi": {}}[codec]
    name = {"jpeg2000": "jpeg2k"}.get(codec, codec)
    return bytes(getattr(imagecodecs, f"{name}_encode")(rgb, **options))


@pytest.mark.parametrize("fmt", ["png", "tiff", "bmp", "webp", "qoi", "avif", "jpegxl", "jpeg2000", "jxl", "jp2"])
@pytest.mark.parametrize("named", [True, False], ids=["by-format", "by-magic"])
def test_every_lossless_codec_decodes_to_the_exact_pixels(tmp_path: Path, fmt: str, named: bool) -> None:
    """A 6x5 RGB image with every value different: equal after decoding, whether the format
    string names the codec or is empty and the payload's first bytes tell it."""
    from uwlpd.recordings.compressed import codec_of

    codec = {"jxl": "jpegxl", "jp2": "jpeg2000"}.get(fmt, fmt)
    rgb = (np.arange(90, dtype=np.uint8).reshape(5, 6, 3) * 2 + 7).astype(np.uint8)
    data = _encoded(codec, rgb)
    assert codec_of(fmt if named else "", data) == codec
    msg = compressed("/camera/color/compressed", T0_NS, fmt if named else "", data)
    rec = _open(tmp_path, [msg, *default_streams(("depth", "thermal"))])
    assert rec.color.frames.dtype == np.uint8
    np.testing.assert_array_equal(rec.color.frames[0], rgb)


def test_16_bit_jpegxl_thermal_keeps_its_values(tmp_path: Path) -> None:
    import imagecodecs

    counts = thermal_frames(1)[0]
    data = bytes(imagecodecs.jpegxl_encode(counts, lossless=True))
    rec = _open(tmp_path, [compressed("/thermal/compressed", T0_NS, "mono16; jpegxl", data),
                           *default_streams(("color", "depth"))])
    assert rec.thermal.frames.dtype == np.uint16
    np.testing.assert_array_equal(rec.thermal.frames[0], counts)


@pytest.mark.parametrize(
    ("fmt", "role"),
    [
        ("jpeg", "color"),
        ("png", "color"),
        ("rgb8; jpeg compressed bgr8", "color"),
        ("mono8; jpeg compressed mono8", "color"),
        ("16UC1; png compressed", "depth"),
        ("16UC1; compressedDepth png", "depth"),
        ("32FC1; compressedDepth", "depth"),
        ("mono16; png compressed", "thermal"),
    ],
)
def test_role_of_compressed_format(fmt: str, role: str) -> None:
    assert role_of_format(fmt) == role


@pytest.mark.parametrize(
    ("encoding", "role"),
    [
        ("rgb8", "color"),
        ("bgra8", "color"),
        ("mono8", "color"),
        ("16UC1", "depth"),
        ("32FC1", "depth"),
        ("mono16", "thermal"),
        ("yuv422", None),
        ("bayer_rggb8", None),
    ],
)
def test_role_of_raw_encoding(encoding: str, role: str | None) -> None:
    assert role_of_encoding(encoding) == role


# --- order, duplicates, sizes ------------------------------------------------------------


def test_out_of_order_messages_are_sorted_by_stamp(tmp_path: Path) -> None:
    frames = color_frames(3)
    ts = stamps(3)
    order = [2, 0, 1]
    msgs = [image(COLOR_TOPIC, ts[k], frames[k], "rgb8") for k in order]
    rec = _open(tmp_path, [*msgs, *default_streams(("depth", "thermal"))])
    assert rec.color.stamps_ns.tolist() == ts
    np.testing.assert_array_equal(rec.color.frames, frames)


def test_duplicate_stamps_keep_the_first_message(tmp_path: Path) -> None:
    frames = color_frames(4)
    ts = stamps(3)
    msgs = [image(COLOR_TOPIC, t, frames[k], "rgb8") for k, t in enumerate([ts[0], ts[1], ts[1], ts[2]])]
    rec = _open(tmp_path, [*msgs, *default_streams(("depth", "thermal"))])
    assert rec.color.stamps_ns.tolist() == ts
    np.testing.assert_array_equal(rec.color.frames, frames[[0, 1, 3]])


def test_frame_size_change_names_the_frame(tmp_path: Path) -> None:
    msgs = [
        image(COLOR_TOPIC, stamps(3)[0], np.zeros((2, 3, 3), np.uint8), "rgb8"),
        image(COLOR_TOPIC, stamps(3)[1], np.zeros((2, 3, 3), np.uint8), "rgb8"),
        image(COLOR_TOPIC, stamps(3)[2], np.zeros((4, 3, 3), np.uint8), "rgb8"),
    ]
    with pytest.raises(StreamShapeError, match=rf"topic {COLOR_TOPIC}: frame 2 is 3x4x3 .* started at 3x2x3"):
        _open(tmp_path, [*msgs, *default_streams(("depth", "thermal"))])


# --- the conversion functions themselves -------------------------------------------------

_LAYOUT = {
    "rgb8": (3, np.uint8),
    "bgr8": (3, np.uint8),
    "rgba8": (4, np.uint8),
    "bgra8": (4, np.uint8),
    "mono8": (1, np.uint8),
    "16UC1": (1, np.uint16),
    "mono16": (1, np.uint16),
    "32FC1": (1, np.float32),
}


@settings(max_examples=40, deadline=None)
@given(
    encoding=st.sampled_from(sorted(_LAYOUT)),
    height=st.integers(1, 4),
    width=st.integers(1, 5),
    pad=st.integers(0, 7),
    bigendian=st.booleans(),
    seed=st.integers(0, 2**16),
)
def test_raw_image_and_convert_match_a_numpy_model(
    encoding: str, height: int, width: int, pad: int, bigendian: bool, seed: int
) -> None:
    channels, dtype = _LAYOUT[encoding]
    rng = np.random.default_rng(seed)
    if dtype == np.float32:
        values = rng.uniform(-1.0, 5.0, (height, width, channels)).astype(np.float32)
    else:
        values = rng.integers(0, np.iinfo(dtype).max, (height, width, channels), endpoint=True).astype(dtype)
    stored = values.astype(np.dtype(dtype).newbyteorder(">" if bigendian else "<"))
    row = stored.reshape(height, -1).view(np.uint8)
    rows = np.concatenate([row, np.full((height, pad), 0xAB, np.uint8)], axis=1)
    image_ = raw_image(
        memoryview(rows.tobytes()), height, width, encoding, row.shape[1] + pad, bigendian, "t"
    )
    role = role_of_encoding(encoding)
    assert role is not None
    out = convert(role, image_, encoding)
    if role == "color":
        rgb = np.repeat(values, 3, axis=2) if channels == 1 else values[..., :3]
        expected = rgb[..., ::-1] if encoding.startswith("bgr") else rgb
        assert out.dtype == np.uint8
    elif encoding == "32FC1":  # float32 rounding may land either side of a half millimetre
        expected = np.where(values[..., 0] > 0, np.rint(values[..., 0].astype(np.float64) * 1000), 0)
        assert out.dtype == np.uint16
        np.testing.assert_allclose(out, expected, rtol=0, atol=1)
        assert np.all((out == 0) == (values[..., 0] <= 0))
        return
    else:
        expected = values[..., 0]
        assert out.dtype == np.uint16
    np.testing.assert_array_equal(out, expected)
