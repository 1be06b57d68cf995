"""Image topics uwlpd cannot read: each named with its topic, encoding or format, and why.

Auto-detection never hides such a topic behind "no depth found": alone it is an
``UnsupportedEncodingError`` listing every image topic; beside readable streams the recording
opens and the missing role's ``MissingStreamError`` lists it; named by an override it is an
``UnsupportedEncodingError`` about that topic.
"""

from __future__ import annotations

import json
import re
import struct
from pathlib import Path

import pytest

from tests.recordings import (
    DEPTH_TOPIC,
    IMAGE,
    T0_NS,
    RawRecord,
    compressed,
    default_streams,
    ros1_records,
    write_mcap,
    write_raw_mcap,
)
from uwlpd.errors import MissingStreamError, RecordingError, UnsupportedEncodingError
from uwlpd.recordings import open_recording
from uwlpd.recordings.compressed import COMPRESSED_CODECS

ENCODINGS = "uwlpd reads the message encodings cdr (ROS 2) and ros1 (ROS 1)"
CODECS = "supported codecs: png, jpeg, tiff, webp, bmp, qoi, avif, jpegxl, jpeg2000"

_JSON_IMAGE = json.dumps({"header": {"stamp": {"sec": 1, "nsec": 0}, "frame_id": "f"}, "height": 1, "width": 2,
                          "encoding": "16UC1", "is_bigendian": 0, "step": 4, "data": [1, 2, 3, 4]}).encode()

FOREIGN: dict[str, RawRecord] = {
    "json": (DEPTH_TOPIC, IMAGE, "jsonschema", b'{"type": "object"}', "json", _JSON_IMAGE),
    "protobuf": (DEPTH_TOPIC, "foxglove.RawImage", "protobuf", b"\x0a\x05a.proto", "protobuf", b"\x08\x01\x10\x02"),
    "flatbuffer": (DEPTH_TOPIC, "foxglove.RawImage", "flatbuffer", b"\x00" * 8, "flatbuffer", b"\x00" * 16),
}
"""An image channel in each encoding uwlpd does not read."""


def _described(record: RawRecord) -> str:
    topic, schema, _, _, encoding, _ = record
    return f"{topic} ({schema}, message encoding {encoding}): message encoding {encoding!r} is not read; {ENCODINGS}"


@pytest.mark.parametrize("encoding", sorted(FOREIGN))
def test_an_image_channel_in_another_encoding_alone(tmp_path: Path, encoding: str) -> None:
    record = FOREIGN[encoding]
    path = write_raw_mcap(tmp_path / "x.mcap", [record, record])
    with pytest.raises(UnsupportedEncodingError) as info:
        open_recording(path)
    assert str(info.value) == f"{path}: no image topic uwlpd can read:\n  - {_described(record)}"
    assert "corrupt" not in str(info.value)


@pytest.mark.parametrize("encoding", sorted(FOREIGN))
def test_an_image_channel_in_another_encoding_beside_readable_ones(tmp_path: Path, encoding: str) -> None:
    record = FOREIGN[encoding]
    path = write_raw_mcap(tmp_path / "x.mcap", [*ros1_records(default_streams(("color", "thermal"))), record])
    rec = open_recording(path)
    assert set(rec.streams) == {"color", "thermal"}
    with pytest.raises(MissingStreamError) as info:
        rec.depth  # noqa: B018
    assert "no depth stream; streams present: color from /camera/color/image_raw (rgb8), thermal from " in str(
        info.value
    )
    assert f"image topics not used:\n  - {_described(record)}\nname the topic to read with --depth-topic" in str(
        info.value
    )
    with pytest.raises(UnsupportedEncodingError, match=re.escape(
        f"{path} topic {DEPTH_TOPIC}: message encoding {encoding!r} is not read; {ENCODINGS}"
    )):
        open_recording(path, depth_topic=DEPTH_TOPIC)


def test_an_image_type_other_than_sensor_msgs(tmp_path: Path) -> None:
    record = ("/cam/raw", "foxglove_msgs/msg/RawImage", "ros2msg", b"", "cdr", b"\x00\x01\x00\x00")
    path = write_raw_mcap(tmp_path / "x.mcap", [record])
    with pytest.raises(UnsupportedEncodingError, match=re.escape(
        "/cam/raw (foxglove_msgs/msg/RawImage, message encoding cdr): message type foxglove_msgs/msg/RawImage is "
        "not read; uwlpd reads sensor_msgs/msg/Image and sensor_msgs/msg/CompressedImage"
    )):
        open_recording(path)


RVL = "16UC1; compressedDepth rvl"
UNSUPPORTED_FORMATS = {
    "h264": b"\x00\x00\x00\x01\x67\x42\x00\x0a",
    RVL: struct.pack("<iff", 0, 0.0, 0.0) + b"\x04\x00\x00\x00\x01\x00\x00\x00",
    "": b"neither a format nor a magic number",
}


@pytest.mark.parametrize("fmt", sorted(UNSUPPORTED_FORMATS))
def test_an_unsupported_compressed_format_alone(tmp_path: Path, fmt: str) -> None:
    path = write_mcap(tmp_path / "x.mcap", [compressed("/cam/compressed", T0_NS, fmt, UNSUPPORTED_FORMATS[fmt])])
    with pytest.raises(UnsupportedEncodingError) as info:
        open_recording(path)
    assert str(info.value) == (
        f"{path}: no image topic uwlpd can read:\n  - /cam/compressed (CompressedImage {fmt!r}): "
        f"compressed format {fmt!r} is not supported; {CODECS}"
    )
    assert CODECS.endswith(", ".join(COMPRESSED_CODECS))


def test_an_unsupported_compressed_depth_is_named_not_just_missing(tmp_path: Path) -> None:
    depth = compressed("/camera/depth/compressedDepth", T0_NS, RVL, UNSUPPORTED_FORMATS[RVL])
    path = write_mcap(tmp_path / "x.mcap", [*default_streams(("color", "thermal")), depth])
    rec = open_recording(path)
    with pytest.raises(MissingStreamError, match=re.escape(
        f"/camera/depth/compressedDepth (CompressedImage {RVL!r}): compressed format {RVL!r} is not supported; "
        f"{CODECS}"
    )):
        rec.require("color", "depth", "thermal")
    with pytest.raises(UnsupportedEncodingError, match=re.escape(
        f"topic /camera/depth/compressedDepth: compressed format {RVL!r} is not supported"
    )):
        open_recording(path, depth_topic="/camera/depth/compressedDepth")


def test_a_supported_format_whose_bytes_do_not_decode(tmp_path: Path) -> None:
    header = b"qoif" + (2).to_bytes(4, "big") + (2).to_bytes(4, "big") + b"\x03\x00"  # 2x2 RGB, sRGB
    path = write_mcap(tmp_path / "x.mcap", [compressed("/cam/compressed", T0_NS, "qoi", header + bytes(3))])
    with pytest.raises(UnsupportedEncodingError, match=re.escape(
        "topic /cam/compressed: cannot decode compressed image of format 'qoi' (qoi)"
    )):
        open_recording(path)


def test_several_candidates_without_a_hint_stay_ambiguous(tmp_path: Path) -> None:
    msgs = ros1_records([*default_streams(("color",)), compressed("/left/compressed", T0_NS, "16UC1; png", b""),
                         compressed("/right/compressed", T0_NS, "16UC1; png", b"")])
    path = write_raw_mcap(tmp_path / "x.mcap", msgs)
    with pytest.raises(RecordingError, match=re.escape(
        "several depth image streams (/left/compressed, /right/compressed); choose one with --depth-topic"
    )):
        open_recording(path)

