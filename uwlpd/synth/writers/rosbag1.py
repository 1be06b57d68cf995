"""ROS 1 bags (v2.0), written with ``rosbags.rosbag1.Writer`` and the Noetic typestore."""

from __future__ import annotations

from pathlib import Path

from rosbags.rosbag1 import Writer

from uwlpd.meta import CameraModel
from uwlpd.synth.writers.base import Topics
from uwlpd.synth.writers.ros1msgs import IMAGE, INFO, Ros1MessageWriter


class Ros1RecordingWriter(Ros1MessageWriter):
    """Writes color, depth and thermal images plus CameraInfo to one ``.bag`` file.

    Args:
        path: output file (must not exist).
        color: color camera intrinsics (depth shares them).
        thermal: thermal camera intrinsics.
        topics: topic names and frame ids.
    """

    def __init__(self, path: Path, color: CameraModel, thermal: CameraModel, topics: Topics) -> None:
        super().__init__(color, thermal, topics)
        self._writer = Writer(path)
        self._writer.open()
        names = {topics.color: IMAGE, topics.depth: IMAGE, topics.thermal: IMAGE,
                 topics.color_info: INFO, topics.thermal_info: INFO}
        self._conn = {t: self._writer.add_connection(t, m, typestore=self._store) for t, m in names.items()}

    def _put(self, topic: str, msgtype: str, stamp_ns: int, data: bytes) -> None:
        self._writer.write(self._conn[topic], stamp_ns, data)

    def close(self) -> None:
        """Write the index and close the bag."""
        self._writer.close()
