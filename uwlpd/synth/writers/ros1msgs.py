"""ROS 1 Image and CameraInfo messages, serialized with the rosbags Noetic typestore.

Shared by the writers whose messages are ROS 1 serialized: ``.bag`` files and MCAP files with
message encoding ``ros1`` (what converting a bag to MCAP gives). A subclass says where the
bytes go (:meth:`Ros1MessageWriter._put`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.typesys import Stores, get_typestore

from uwlpd.meta import CameraModel
from uwlpd.synth.writers.base import Topics, camera_info_fields, split_stamp

IMAGE = "sensor_msgs/msg/Image"
INFO = "sensor_msgs/msg/CameraInfo"


def ros1_store() -> Any:
    """The rosbags ROS 1 Noetic typestore."""
    return get_typestore(Stores.ROS1_NOETIC)


def ros1_msgdef(msgtype: str) -> str:
    """Full ROS 1 message definition of ``msgtype`` with its dependent types (``MSG:`` blocks)."""
    text, _md5 = ros1_store().generate_msgdef(msgtype, ros_version=1)
    return str(text)


class Ros1MessageWriter:
    """Color, depth and thermal images plus CameraInfo as ROS 1 serialized messages.

    Args:
        color: color camera intrinsics (depth shares them).
        thermal: thermal camera intrinsics.
        topics: topic names and frame ids.
    """

    def __init__(self, color: CameraModel, thermal: CameraModel, topics: Topics) -> None:
        self._store = ros1_store()
        self._topics = topics
        self._infos = {topics.color_info: camera_info_fields(color), topics.thermal_info: camera_info_fields(thermal)}
        self._seq: dict[str, int] = {}

    def _put(self, topic: str, msgtype: str, stamp_ns: int, data: bytes) -> None:
        """Store one serialized message of ``msgtype`` on ``topic``, stamped ``stamp_ns``."""
        raise NotImplementedError

    def _header(self, topic: str, stamp_ns: int, frame_id: str) -> Any:
        seq = self._seq.get(topic, 0)
        self._seq[topic] = seq + 1
        sec, nsec = split_stamp(stamp_ns)
        time_cls = self._store.types["builtin_interfaces/msg/Time"]
        return self._store.types["std_msgs/msg/Header"](seq=seq, stamp=time_cls(sec=sec, nanosec=nsec),
                                                        frame_id=frame_id)

    def _image(self, topic: str, stamp_ns: int, frame_id: str, img: NDArray[Any], encoding: str) -> None:
        h, w = img.shape[:2]
        data = np.frombuffer(np.ascontiguousarray(img).tobytes(), dtype=np.uint8)
        msg = self._store.types[IMAGE](header=self._header(topic, stamp_ns, frame_id), height=h, width=w,
                                       encoding=encoding, is_bigendian=0, step=img.strides[0], data=data)
        self._put(topic, IMAGE, stamp_ns, bytes(self._store.serialize_ros1(msg, IMAGE)))

    def _info(self, topic: str, stamp_ns: int, frame_id: str) -> None:
        f = self._infos[topic]
        roi = self._store.types["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        msg = self._store.types[INFO](
            header=self._header(topic, stamp_ns, frame_id), height=int(str(f["height"])), width=int(str(f["width"])),
            distortion_model=str(f["distortion_model"]), D=np.array(f["d"], np.float64),
            K=np.array(f["k"], np.float64), R=np.array(f["r"], np.float64), P=np.array(f["p"], np.float64),
            binning_x=0, binning_y=0, roi=roi,
        )
        self._put(topic, INFO, stamp_ns, bytes(self._store.serialize_ros1(msg, INFO)))

    def write_color(self, stamp_ns: int, rgb: NDArray[np.uint8]) -> None:
        """Write one (H, W, 3) uint8 RGB frame (rgb8) and its CameraInfo."""
        self._image(self._topics.color, stamp_ns, self._topics.color_frame_id, rgb, "rgb8")
        self._info(self._topics.color_info, stamp_ns, self._topics.color_frame_id)

    def write_depth(self, stamp_ns: int, depth_mm: NDArray[np.uint16]) -> None:
        """Write one (H, W) uint16 depth frame (16UC1, millimetres)."""
        self._image(self._topics.depth, stamp_ns, self._topics.color_frame_id, depth_mm, "16UC1")

    def write_thermal(self, stamp_ns: int, counts: NDArray[np.uint16]) -> None:
        """Write one (h, w) uint16 thermal frame (mono16, centikelvin) and its CameraInfo."""
        self._image(self._topics.thermal, stamp_ns, self._topics.thermal_frame_id, counts, "mono16")
        self._info(self._topics.thermal_info, stamp_ns, self._topics.thermal_frame_id)
