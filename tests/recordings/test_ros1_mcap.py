"""ROS 1 messages in MCAP (message encoding ``ros1``): bags converted to MCAP, and hand-built ones."""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.recordings import (
    COLOR_TOPIC,
    DEPTH_TOPIC,
    IMAGE,
    T0_NS,
    THERMAL_TOPIC,
    bag_to_mcap,
    camera_info,
    color_frames,
    compressed,
    default_streams,
    image,
    ros1_records,
    stamps,
    thermal_frames,
    write_bag,
    write_raw_mcap,
)
from uwlpd.errors import MissingStreamError
from uwlpd.recordings import open_recording
from uwlpd.recordings.msgtypes import normalize_msgtype

K = [5.0, 0, 1.5, 0, 6.0, 0.5, 0, 0, 1]


def _color_only() -> list:
    """Two 3x2 rgb8 frames flagged big-endian (meaningless for 8 bits) and a CameraInfo."""
    frames = [image(COLOR_TOPIC, t, f, "rgb8", bigendian=True) for t, f in zip(stamps(2), color_frames(2), strict=True)]
    return [*frames, camera_info("/camera/color/camera_info", T0_NS, 3, 2, K, [0.1, -0.2, 0, 0, 0])]


@pytest.fixture
def color_bag_and_mcap(tmp_path: Path) -> tuple[Path, Path]:
    bag = write_bag(tmp_path / "color.bag", _color_only())
    return bag, bag_to_mcap(bag, tmp_path / "color.mcap")


def test_the_conversion_is_a_ros1_mcap(color_bag_and_mcap: tuple[Path, Path]) -> None:
    from mcap.reader import make_reader

    with open(color_bag_and_mcap[1], "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    channels = {c.topic: (c.message_encoding, summary.schemas[c.schema_id]) for c in summary.channels.values()}
    encoding, schema = channels[COLOR_TOPIC]
    assert (encoding, schema.name, schema.encoding) == ("ros1", "sensor_msgs/Image", "ros1msg")
    assert b"MSG: std_msgs/Header" in schema.data


@pytest.mark.parametrize("which", [0, 1], ids=["bag", "mcap"])
def test_color_only_bag_and_its_mcap_decode_to_the_pixels_written(
    color_bag_and_mcap: tuple[Path, Path], which: int
) -> None:
    path = color_bag_and_mcap[which]
    rec = open_recording(path)
    assert rec.format == ("ros1", "mcap")[which]
    assert set(rec.streams) == {"color"} and rec.unused == ()
    assert rec.color.topic == COLOR_TOPIC and rec.color.encoding == "rgb8"
    assert rec.color.frames.dtype == np.uint8
    assert rec.color.frames.tolist() == color_frames(2).tolist()
    assert rec.color.stamps_ns.tolist() == stamps(2)
    assert rec.cameras["color"].model_dump() == {
        "width": 3, "height": 2, "fx": 5.0, "fy": 6.0, "cx": 1.5, "cy": 0.5, "distortion": [0.1, -0.2, 0, 0, 0],
    }
    for role in ("depth", "thermal"):
        with pytest.raises(MissingStreamError, match=re.escape(
            f"{path}: no {role} stream; streams present: color from {COLOR_TOPIC} (rgb8)"
        )):
            rec.stream(role)


def test_big_endian_16_bit_in_a_bag_and_its_mcap(tmp_path: Path) -> None:
    """``is_bigendian=1``: bytes 01 02 are 258 in mono16 and 16UC1, in both containers."""
    shape = np.zeros((1, 2), np.uint16)
    msgs = [
        image(THERMAL_TOPIC, T0_NS, shape, "mono16", bigendian=True, payload=b"\x01\x02\xff\xfe"),
        image(DEPTH_TOPIC, T0_NS, shape, "16UC1", bigendian=True, payload=b"\x03\xe8\x00\x01"),
    ]
    bag = write_bag(tmp_path / "be.bag", msgs)
    for path in (bag, bag_to_mcap(bag, tmp_path / "be.mcap")):
        rec = open_recording(path)
        assert set(rec.streams) == {"depth", "thermal"}
        assert rec.thermal.frames[0].tolist() == [[258, 65534]]
        assert rec.depth.frames[0].tolist() == [[1000, 1]]
        assert rec.thermal.frames.dtype == rec.depth.frames.dtype == np.dtype(np.uint16)


@pytest.mark.parametrize("spelling", ["ros1", "ros2"])
def test_three_streams_and_compressed_images_in_a_ros1_mcap(tmp_path: Path, spelling: str) -> None:
    """Schema names ``sensor_msgs/Image`` (ROS 1) or ``sensor_msgs/msg/Image`` both work."""
    rgb = color_frames(1)[0]
    ok, png = cv2.imencode(".png", np.ascontiguousarray(rgb[..., ::-1]))
    assert ok
    msgs = [*default_streams(), compressed("/usb_cam/compressed", T0_NS + 5, "png", png.tobytes())]
    names = None if spelling == "ros1" else {m: m for m in (IMAGE, "sensor_msgs/msg/CompressedImage")}
    path = write_raw_mcap(tmp_path / "three.mcap", ros1_records(msgs, names))
    rec = open_recording(path)
    assert rec.color.topic == COLOR_TOPIC  # the name hint "color"
    assert rec.color.frames.tolist() == color_frames(2).tolist()
    assert rec.thermal.frames.tolist() == thermal_frames(2).tolist()
    assert rec.depth.frames[1].tolist() == [[101, 201, 301], [401, 501, 601]]
    assert [str(u) for u in rec.unused] == [
        f"/usb_cam/compressed (CompressedImage 'png'): a color stream by its encoding, but color is {COLOR_TOPIC}"
    ]
    rec = open_recording(path, color_topic="/usb_cam/compressed")
    assert rec.color.frames.tolist() == [rgb.tolist()] and rec.color.stamps_ns.tolist() == [T0_NS + 5]


@pytest.mark.parametrize(
    ("name", "normalized"),
    [
        ("sensor_msgs/Image", "sensor_msgs/msg/Image"),
        ("sensor_msgs/msg/Image", "sensor_msgs/msg/Image"),
        ("sensor_msgs::msg::CompressedImage", "sensor_msgs/msg/CompressedImage"),
        ("foxglove.RawImage", "foxglove.RawImage"),
        (" std_msgs/String ", "std_msgs/msg/String"),
    ],
)
def test_type_names_are_normalized_in_one_place(name: str, normalized: str) -> None:
    assert normalize_msgtype(name) == normalized
