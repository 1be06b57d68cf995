"""Tests of ``uwlpd.recordings``, with helpers that hand-build small recordings.

Every recording is made in ``tmp_path``: the helpers write ``sensor_msgs/msg/Image``,
``CompressedImage`` and ``CameraInfo`` with ``mcap_ros2.writer.Writer`` and the full message
definitions from the rosbags Humble typestore (the writer needs the dependent types too); the
same messages ROS 1 serialized into a bag (rosbags' Writer) or into an MCAP of any channels
(``mcap.writer.Writer``), and a bag converted to MCAP the way ``mcap convert`` does it.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"

COLOR_TOPIC = "/camera/color/image_raw"
DEPTH_TOPIC = "/camera/depth/image_raw"
THERMAL_TOPIC = "/thermal/image_raw"

T0_NS = 1_700_000_000_000_000_000
"""First stamp of the hand-built recordings, ns since the epoch."""
PERIOD_NS = 33_000_000

Message = tuple[str, str, dict[str, Any]]
"""(topic, message type, message fields)."""


@cache
def msgdef(msgtype: str) -> str:
    """Full ROS 2 message definition of ``msgtype``, dependent types included."""
    from rosbags.typesys import Stores, get_typestore

    text, _ = get_typestore(Stores.ROS2_HUMBLE).generate_msgdef(msgtype, ros_version=2)
    return str(text)


def header(stamp_ns: int, frame_id: str = "camera_optical_frame") -> dict[str, Any]:
    return {
        "stamp": {"sec": stamp_ns // 1_000_000_000, "nanosec": stamp_ns % 1_000_000_000},
        "frame_id": frame_id,
    }


def image(
    topic: str,
    stamp_ns: int,
    pixels: np.ndarray,
    encoding: str,
    *,
    step: int | None = None,
    bigendian: bool = False,
    payload: bytes | None = None,
    frame_id: str = "camera_optical_frame",
) -> Message:
    """An Image message whose payload is ``pixels``' bytes (or ``payload``), rows ``step`` bytes."""
    h, w = pixels.shape[:2]
    data = np.ascontiguousarray(pixels).tobytes() if payload is None else payload
    fields = {
        "header": header(stamp_ns, frame_id),
        "height": h,
        "width": w,
        "encoding": encoding,
        "is_bigendian": int(bigendian),
        "step": pixels.strides[0] if step is None else step,
        "data": data,
    }
    return topic, IMAGE, fields


def compressed(topic: str, stamp_ns: int, fmt: str, data: bytes) -> Message:
    """A CompressedImage message."""
    return topic, COMPRESSED, {"header": header(stamp_ns), "format": fmt, "data": bytes(data)}


def camera_info(
    topic: str, stamp_ns: int, width: int, height: int, k: Sequence[float], d: Sequence[float]
) -> Message:
    """A CameraInfo message with intrinsics ``k`` (row-major 3x3) and distortion ``d``."""
    fields = {
        "header": header(stamp_ns),
        "height": height,
        "width": width,
        "distortion_model": "plumb_bob",
        "d": list(d),
        "k": list(k),
        "r": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
        "p": [0.0] * 12,
        "binning_x": 0,
        "binning_y": 0,
        "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False},
    }
    return topic, CAMERA_INFO, fields


def write_mcap(path: Path, messages: Iterable[Message]) -> Path:
    """Write ``messages`` in the given order (log time = position) to a ROS 2 MCAP."""
    from mcap_ros2.writer import Writer

    with open(path, "wb") as fh:
        writer = Writer(fh)
        schemas: dict[str, Any] = {}
        for log_time, (topic, msgtype, fields) in enumerate(messages):
            if msgtype not in schemas:
                schemas[msgtype] = writer.register_msgdef(msgtype, msgdef(msgtype))
            writer.write_message(topic, schemas[msgtype], fields, log_time=log_time, publish_time=log_time)
        writer.finish()
    return path


def depth_frames(n: int = 2) -> np.ndarray:
    """(n, 2, 3) uint16 mm: frame k is ``[[1, 2, 3], [4, 5, 6]] * 100 + k``."""
    return (np.arange(1, 7, dtype=np.uint16).reshape(2, 3) * 100)[None] + np.arange(n, dtype=np.uint16)[
        :, None, None
    ]


def thermal_frames(n: int = 2) -> np.ndarray:
    """(n, 2, 4) uint16 counts around 30,000 cK: frame k is ``30000 + [0..7] + 10 k``."""
    base = 30_000 + np.arange(8, dtype=np.uint16).reshape(2, 4)
    return base[None] + (10 * np.arange(n, dtype=np.uint16))[:, None, None]


def color_frames(n: int = 2) -> np.ndarray:
    """(n, 2, 3, 3) uint8 RGB: frame k is ``[0..17] + 20 k``."""
    base = np.arange(18, dtype=np.uint8).reshape(2, 3, 3)
    return base[None] + (20 * np.arange(n, dtype=np.uint8))[:, None, None, None]


def stamps(n: int = 2, offset_ns: int = 0) -> list[int]:
    return [T0_NS + offset_ns + k * PERIOD_NS for k in range(n)]


def default_streams(roles: Iterable[str] = ("color", "depth", "thermal"), n: int = 2) -> list[Message]:
    """Plain rgb8 / 16UC1 / mono16 messages of the roles in ``roles`` (frames as above)."""
    out: list[Message] = []
    if "color" in roles:
        out += [image(COLOR_TOPIC, t, f, "rgb8") for t, f in zip(stamps(n), color_frames(n), strict=True)]
    if "depth" in roles:
        out += [
            image(DEPTH_TOPIC, t, f, "16UC1")
            for t, f in zip(stamps(n, 1_000_000), depth_frames(n), strict=True)
        ]
    if "thermal" in roles:
        out += [
            image(THERMAL_TOPIC, t, f, "mono16")
            for t, f in zip(stamps(n, 11_000_000), thermal_frames(n), strict=True)
        ]
    return out


# --- ROS 1: bags, MCAPs of ROS 1 messages, MCAPs of any channel ------------------------

ROS1_NAMES = {
    IMAGE: "sensor_msgs/Image",
    COMPRESSED: "sensor_msgs/CompressedImage",
    CAMERA_INFO: "sensor_msgs/CameraInfo",
}
"""Message type names as ROS 1 (and an MCAP converted from a bag) spells them."""

RawRecord = tuple[str, str, str, bytes, str, bytes]
"""(topic, schema name, schema encoding, schema data, message encoding, message bytes)."""


@cache
def ros1_store() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC)


@cache
def ros1_msgdef(msgtype: str) -> str:
    """Full ROS 1 message definition of ``msgtype`` (``MSG:`` blocks of its dependent types)."""
    text, _ = ros1_store().generate_msgdef(msgtype, ros_version=1)
    return str(text)


def ros1_bytes(msgtype: str, fields: dict[str, Any]) -> bytes:
    """The fields of a :data:`Message` (as the helpers above make them) ROS 1 serialized."""
    store = ros1_store()
    types = store.types
    stamp = fields["header"]["stamp"]
    time = types["builtin_interfaces/msg/Time"](sec=stamp["sec"], nanosec=stamp["nanosec"])
    hdr = types["std_msgs/msg/Header"](seq=0, stamp=time, frame_id=fields["header"]["frame_id"])
    rest = {k: v for k, v in fields.items() if k != "header"}
    if "data" in rest:
        rest["data"] = np.frombuffer(rest["data"], np.uint8)
    if msgtype == CAMERA_INFO:
        rest = {k.upper() if k in {"d", "k", "r", "p"} else k: v for k, v in rest.items()}
        rest.update({k: np.array(rest[k], np.float64) for k in "DKRP"})
        rest["roi"] = types["sensor_msgs/msg/RegionOfInterest"](**rest["roi"])
    return bytes(store.serialize_ros1(types[msgtype](header=hdr, **rest), msgtype))


def ros1_records(messages: Iterable[Message], schema_names: dict[str, str] | None = None) -> list[RawRecord]:
    """``messages`` as ROS 1 records of an MCAP (schema encoding ros1msg, message encoding ros1)."""
    names = schema_names or ROS1_NAMES
    return [
        (topic, names[msgtype], "ros1msg", ros1_msgdef(msgtype).encode(), "ros1", ros1_bytes(msgtype, fields))
        for topic, msgtype, fields in messages
    ]


def write_raw_mcap(path: Path, records: Iterable[RawRecord], profile: str = "") -> Path:
    """Write records of any schema and message encoding (log time = position) to an MCAP."""
    from mcap.writer import Writer

    with open(path, "wb") as fh:
        writer = Writer(fh)
        writer.start(profile=profile, library="uwlpd tests")
        schemas: dict[tuple[str, str, bytes], int] = {}
        channels: dict[str, int] = {}
        for log_time, (topic, name, schema_encoding, schema_data, message_encoding, data) in enumerate(records):
            key = (name, schema_encoding, schema_data)
            if key not in schemas:
                schemas[key] = writer.register_schema(name, schema_encoding, schema_data)
            if topic not in channels:
                channels[topic] = writer.register_channel(topic, message_encoding, schemas[key])
            writer.add_message(channels[topic], log_time=log_time, data=data, publish_time=log_time)
        writer.finish()
    return path


def write_bag(path: Path, messages: Iterable[Message]) -> Path:
    """Write ``messages`` to a ROS 1 bag with rosbags' Writer (log time = position, ns)."""
    from rosbags.rosbag1 import Writer

    store = ros1_store()
    with Writer(path) as writer:
        conns: dict[str, Any] = {}
        for log_time, (topic, msgtype, fields) in enumerate(messages):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conns[topic], log_time, ros1_bytes(msgtype, fields))
    return path


def bag_to_mcap(bag: Path, out: Path) -> Path:
    """Convert a bag as ``mcap convert`` does: ROS 1 type names and definitions, the message bytes as stored."""
    from rosbags.rosbag1 import Reader

    with Reader(bag) as reader:
        records = [
            (c.topic, c.msgtype.replace("/msg/", "/"), "ros1msg", c.msgdef.data.encode(), "ros1", bytes(raw))
            for c, _t, raw in reader.messages()
        ]
    return write_raw_mcap(out, records, profile="ros1")
