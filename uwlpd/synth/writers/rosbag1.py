"""ROS 1 bags (v2.0), written with ``rosbags.rosbag1.Writer`` and the Noetic typestore."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.rosbag1 import Writer
from rosbags.typesys import Stores, get_typestore

from uwlpd.meta import CameraModel
from uwlpd.synth.writers.base import Topics, camera_info_fields, split_stamp

_IMAGE = "sensor_msgs/msg/Image"
_INFO = "sensor_msgs/msg/CameraInfo"


class Ros1RecordingWriter:
    """Writes color, depth and thermal images plus CameraInfo to one ``.bag`` file.

    Args:
        path: output file (must not exist).
        color: color camera intrinsics (depth shares them).
        thermal: thermal camera intrinsics.
        topics: topic names and frame ids.
    """

    def __init__(self, path: Path, color: CameraModel, thermal: CameraModel, topics: Topics) -> None:
        self._store = get_typestore(Stores.ROS1_NOETIC)
        self._writer = Writer(path)
        self._writer.open()
        self._topics = topics
        names = (topics.color, topics.depth, topics.thermal)
        self._conn = {t: self._writer.add_connection(t, _IMAGE, typestore=self._store) for t in names}
        for t in (topics.color_info, topics.thermal_info):
            self._conn[t] = self._writer.add_connection(t, _INFO, typestore=self._store)
        self._infos = {
            topics.color_info: camera_info_fields(color),
            topics.thermal_info: camera_info_fields(thermal),
        }
        self._seq: dict[str, int] = {}

    def _header(self, topic: str, stamp_ns: int, frame_id: str) -> Any:
        seq = self._seq.get(topic, 0)
        self._seq[topic] = seq + 1
        sec, nsec = split_stamp(stamp_ns)
        time_cls = self._store.types["builtin_interfaces/msg/Time"]
        return self._store.types["std_msgs/msg/Header"](
            seq=seq, stamp=time_cls(sec=sec, nanosec=nsec), frame_id=frame_id
        )

    def _image(self, topic: str, stamp_ns: int, frame_id: str, img: NDArray[Any], encoding: str) -> None:
        h, w = img.shape[:2]
        data = np.frombuffer(np.ascontiguousarray(img).tobytes(), dtype=np.uint8)
        msg = self._store.types[_IMAGE](
            header=self._header(topic, stamp_ns, frame_id),
            height=h,
            width=w,
            encoding=encoding,
            is_bigendian=0,
            step=img.strides[0],
            data=data,
        )
        self._writer.write(self._conn[topic], stamp_ns, self._store.serialize_ros1(msg, _IMAGE))

    def _info(self, topic: str, stamp_ns: int, frame_id: str) -> None:
        f = self._infos[topic]
        roi = self._store.types["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        msg = self._store.types[_INFO](
            header=self._header(topic, stamp_ns, frame_id),
            height=int(str(f["height"])),
            width=int(str(f["width"])),
            distortion_model=str(f["distortion_model"]),
            D=np.array(f["d"], np.float64),
            K=np.array(f["k"], np.float64),
            R=np.array(f["r"], np.float64),
            P=np.array(f["p"], np.float64),
            binning_x=0,
            binning_y=0,
            roi=roi,
        )
        self._writer.write(self._conn[topic], stamp_ns, self._store.serialize_ros1(msg, _INFO))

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

    def close(self) -> None:
        """Write the index and close the bag."""
        self._writer.close()
