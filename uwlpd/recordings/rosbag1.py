"""ROS 1 bags, read with ``rosbags``; image payloads take the direct path."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping
from typing import Any

from uwlpd.errors import CorruptRecordingError
from uwlpd.meta.trial import CameraModel
from uwlpd.recordings.base import Recording, camera_from_k, choose_streams, read_sidecar
from uwlpd.recordings.cdr import ImageHeader, parse_ros1_compressed, parse_ros1_image
from uwlpd.recordings.decode import COMPRESSED, IMAGE_TYPES, candidate, decode_stream
from uwlpd.recordings.info import cameras_by_namespace

CAMERA_INFO = "sensor_msgs/msg/CameraInfo"


def read_rosbag1(path: str, overrides: Mapping[str, str | None]) -> Recording:
    """Read a ROS 1 ``.bag`` into a :class:`Recording`."""
    from rosbags.rosbag1 import Reader
    from rosbags.rosbag1.reader import ReaderError
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    images: dict[str, list[ImageHeader]] = defaultdict(list)
    types: dict[str, str] = {}
    models: dict[str, CameraModel] = {}
    try:
        with Reader(path) as reader:
            for conn, _t, raw in reader.messages():
                if conn.msgtype in IMAGE_TYPES:
                    parse = parse_ros1_compressed if conn.msgtype == COMPRESSED else parse_ros1_image
                    images[conn.topic].append(parse(raw, f"{path} topic {conn.topic}"))
                    types[conn.topic] = conn.msgtype
                elif conn.msgtype == CAMERA_INFO and conn.topic not in models:
                    models[conn.topic] = _model(store.deserialize_ros1(raw, conn.msgtype))
    except (ReaderError, OSError, ValueError, KeyError) as exc:
        raise CorruptRecordingError(f"{path}: not a readable ROS 1 bag (truncated or corrupt: {exc})") from None
    cands = [candidate(t, types[t], msgs[0]) for t, msgs in images.items()]
    chosen = choose_streams(cands, overrides, path)
    streams = {role: decode_stream(role, t, types[t], images[t], path) for role, t in chosen.items()}
    return Recording(path, "ros1", streams, cameras_by_namespace(chosen, models), read_sidecar(path))


def _model(msg: Any) -> CameraModel:
    k = getattr(msg, "K", None)
    d = getattr(msg, "D", None)
    return camera_from_k(msg.width, msg.height, list(k if k is not None else msg.k),
                         list(d if d is not None else msg.d))
