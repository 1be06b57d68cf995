"""ROS 1 bags, read with ``rosbags``; image payloads take the direct path."""

from __future__ import annotations

from collections.abc import Mapping

from uwlpd.errors import CorruptRecordingError
from uwlpd.meta.trial import CameraModel
from uwlpd.recordings.base import Recording, read_sidecar
from uwlpd.recordings.decode import ImageTopics
from uwlpd.recordings.info import decode_ros1_info, model_of_info
from uwlpd.recordings.msgtypes import CAMERA_INFO, ROS1, is_image_like, normalize_msgtype


def read_rosbag1(path: str, overrides: Mapping[str, str | None]) -> Recording:
    """Read a ROS 1 ``.bag`` into a :class:`Recording` of the streams it holds."""
    from rosbags.rosbag1 import Reader
    from rosbags.rosbag1.reader import ReaderError

    topics = ImageTopics(path)
    models: dict[str, CameraModel | None] = {}
    try:
        with Reader(path) as reader:
            for conn, _t, raw in reader.messages():
                msgtype = normalize_msgtype(conn.msgtype)
                if is_image_like(msgtype):
                    topics.add(conn.topic, msgtype, ROS1, raw)
                elif msgtype == CAMERA_INFO and conn.topic not in models:
                    models[conn.topic] = model_of_info(decode_ros1_info(raw))
    except (ReaderError, OSError, ValueError, KeyError) as exc:
        raise CorruptRecordingError(f"{path}: not a readable ROS 1 bag (truncated or corrupt: {exc})") from None
    return topics.recording("ros1", overrides, models, read_sidecar(path))
