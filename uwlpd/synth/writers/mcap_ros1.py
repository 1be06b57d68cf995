"""MCAP recordings of ROS 1 messages (profile ``ros1``, message encoding ``ros1``, schema
encoding ``ros1msg``): what converting a ROS 1 bag to MCAP gives."""

from __future__ import annotations

from pathlib import Path
from typing import BinaryIO

from mcap.writer import CompressionType, Writer

from uwlpd.meta import CameraModel
from uwlpd.synth.writers.base import Topics
from uwlpd.synth.writers.mcap import LATENCY_NS
from uwlpd.synth.writers.ros1msgs import IMAGE, INFO, Ros1MessageWriter, ros1_msgdef

ROS1_NAMES = {IMAGE: "sensor_msgs/Image", INFO: "sensor_msgs/CameraInfo"}
"""Schema names as ROS 1 spells them."""


class McapRos1RecordingWriter(Ros1MessageWriter):
    """Writes color, depth and thermal images plus CameraInfo to one ``.mcap`` of ROS 1 messages.

    Args:
        path: output file.
        color: color camera intrinsics (depth shares them).
        thermal: thermal camera intrinsics.
        topics: topic names and frame ids.
    """

    def __init__(self, path: Path, color: CameraModel, thermal: CameraModel, topics: Topics) -> None:
        super().__init__(color, thermal, topics)
        self._file: BinaryIO = open(path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._file, chunk_size=4 * 1024 * 1024, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros1", library="uwlpd")
        schemas = {
            msgtype: self._writer.register_schema(name, "ros1msg", ros1_msgdef(msgtype).encode())
            for msgtype, name in ROS1_NAMES.items()
        }
        names = {topics.color: IMAGE, topics.depth: IMAGE, topics.thermal: IMAGE,
                 topics.color_info: INFO, topics.thermal_info: INFO}
        self._channels = {t: self._writer.register_channel(t, "ros1", schemas[m]) for t, m in names.items()}
        self._sequence: dict[str, int] = {}

    def _put(self, topic: str, msgtype: str, stamp_ns: int, data: bytes) -> None:
        seq = self._sequence.get(topic, 0)
        self._sequence[topic] = seq + 1
        log = stamp_ns + LATENCY_NS
        self._writer.add_message(self._channels[topic], log_time=log, data=data, publish_time=log, sequence=seq)

    def close(self) -> None:
        """Write the summary and close the file."""
        self._writer.finish()  # type: ignore[no-untyped-call]
        self._file.close()
