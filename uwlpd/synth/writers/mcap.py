"""ROS 2 MCAP recordings (profile ros2, cdr), written with ``mcap`` + ``mcap_ros2.writer``."""

from __future__ import annotations

from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from mcap.writer import CompressionType
from mcap_ros2.writer import Writer
from numpy.typing import NDArray
from rosbags.typesys import Stores, get_typestore

from uwlpd.meta import CameraModel
from uwlpd.synth.writers.base import Topics, camera_info_fields, split_stamp

LATENCY_NS = 1_800_000
"""Log time = header stamp + this transport latency."""


def ros2_msgdef(msgtype: str) -> str:
    """Full ROS 2 message definition text of ``msgtype`` including its dependent types."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return str(text)


class McapRecordingWriter:
    """Writes color, depth and thermal images plus CameraInfo to one ``.mcap`` file.

    Args:
        path: output file.
        color: color camera intrinsics (depth shares them).
        thermal: thermal camera intrinsics.
        topics: topic names and frame ids.
    """

    def __init__(self, path: Path, color: CameraModel, thermal: CameraModel, topics: Topics) -> None:
        self._file: BinaryIO = open(path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._file, chunk_size=4 * 1024 * 1024, compression=CompressionType.ZSTD)
        self._image = self._writer.register_msgdef(
            "sensor_msgs/msg/Image", ros2_msgdef("sensor_msgs/msg/Image")
        )
        self._info = self._writer.register_msgdef(
            "sensor_msgs/msg/CameraInfo", ros2_msgdef("sensor_msgs/msg/CameraInfo")
        )
        self._topics = topics
        self._color_info = camera_info_fields(color)
        self._thermal_info = camera_info_fields(thermal)
        self._seq: dict[str, int] = {}

    def _write(self, topic: str, schema: Any, msg: dict[str, Any], stamp_ns: int) -> None:
        seq = self._seq.get(topic, 0)
        self._seq[topic] = seq + 1
        log = stamp_ns + LATENCY_NS
        self._writer.write_message(topic, schema, msg, log_time=log, publish_time=log, sequence=seq)

    def _image_msg(self, stamp_ns: int, frame_id: str, img: NDArray[Any], encoding: str) -> dict[str, Any]:
        sec, nsec = split_stamp(stamp_ns)
        h, w = img.shape[:2]
        return {
            "header": {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": frame_id},
            "height": h,
            "width": w,
            "encoding": encoding,
            "is_bigendian": 0,
            "step": img.strides[0],
            "data": np.ascontiguousarray(img).tobytes(),
        }

    def _info_msg(self, stamp_ns: int, frame_id: str, fields: dict[str, object]) -> dict[str, Any]:
        sec, nsec = split_stamp(stamp_ns)
        roi = {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}
        return {
            "header": {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": frame_id},
            **fields,
            "roi": roi,
        }

    def write_color(self, stamp_ns: int, rgb: NDArray[np.uint8]) -> None:
        """Write one (H, W, 3) uint8 RGB frame and its CameraInfo."""
        fid = self._topics.color_frame_id
        self._write(self._topics.color, self._image, self._image_msg(stamp_ns, fid, rgb, "rgb8"), stamp_ns)
        self._write(
            self._topics.color_info, self._info, self._info_msg(stamp_ns, fid, self._color_info), stamp_ns
        )

    def write_depth(self, stamp_ns: int, depth_mm: NDArray[np.uint16]) -> None:
        """Write one (H, W) uint16 depth frame (16UC1, millimetres)."""
        msg = self._image_msg(stamp_ns, self._topics.color_frame_id, depth_mm, "16UC1")
        self._write(self._topics.depth, self._image, msg, stamp_ns)

    def write_thermal(self, stamp_ns: int, counts: NDArray[np.uint16]) -> None:
        """Write one (h, w) uint16 thermal frame (mono16, centikelvin) and its CameraInfo."""
        fid = self._topics.thermal_frame_id
        self._write(
            self._topics.thermal, self._image, self._image_msg(stamp_ns, fid, counts, "mono16"), stamp_ns
        )
        self._write(
            self._topics.thermal_info, self._info, self._info_msg(stamp_ns, fid, self._thermal_info), stamp_ns
        )

    def close(self) -> None:
        """Write the summary and close the file."""
        self._writer.finish()  # type: ignore[no-untyped-call]
        self._file.close()
