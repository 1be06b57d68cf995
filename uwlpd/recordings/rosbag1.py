"""ROS 1 bags, read with ``rosbags``; image payloads take the direct path.

A bag carries no checksums. What is detected: a file cut short (rosbags reads the index at the
end, and every record it points to must be there), damaged record headers and chunk structure,
compressed chunks that do not decompress, and messages whose fixed layout does not hold (a
payload or string longer than the message). What is not: a changed byte inside an image payload
or in a header field that stays plausible (a stamp) reads as data (docs/recordings.md).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

from uwlpd.errors import CorruptRecordingError
from uwlpd.meta.trial import CameraModel
from uwlpd.recordings.base import Recording, read_sidecar
from uwlpd.recordings.compressed import DEFAULT_MAX_IMAGE_PIXELS
from uwlpd.recordings.decode import ImageTopics
from uwlpd.recordings.info import checked_model, decode_ros1_info
from uwlpd.recordings.msgtypes import CAMERA_INFO, ROS1, is_image_like, normalize_msgtype


def read_rosbag1(path: str, overrides: Mapping[str, str | None],
                 max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS) -> Recording:
    """Read a ROS 1 ``.bag`` into a :class:`Recording` of the streams it holds.

    Raises:
        NoImageStreamsError, RecordingError, UnsupportedEncodingError, ImageTooLargeError,
        CorruptRecordingError (truncated, damaged record structure).
    """
    topics = ImageTopics(path, max_image_pixels)
    models: dict[str, CameraModel | None] = {}
    for topic, msgtype, raw in _messages(path):
        if is_image_like(msgtype):
            topics.add(topic, msgtype, ROS1, raw)
        elif msgtype == CAMERA_INFO and topic not in models:
            models[topic] = checked_model(f"{path} topic {topic}", decode_ros1_info, raw)
    return topics.recording("ros1", overrides, models, read_sidecar(path))


def _messages(path: str) -> Iterator[tuple[str, str, Any]]:
    """``(topic, normalized type, raw bytes)`` of every message; any failure of the bag reader
    on these bytes is a :class:`CorruptRecordingError`."""
    from rosbags.rosbag1 import Reader

    try:
        with Reader(path) as reader:
            for conn, _t, raw in reader.messages():
                yield conn.topic, normalize_msgtype(conn.msgtype), raw
    except Exception as exc:  # ReaderError, struct, zlib/bz2/lz4 and decoding errors alike
        raise CorruptRecordingError(
            f"{path}: not a readable ROS 1 bag (truncated or corrupt: {type(exc).__name__}: {exc})"
        ) from None
