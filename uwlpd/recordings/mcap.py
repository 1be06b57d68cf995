"""ROS 2 MCAP recordings (profile ros2, cdr).

Image payloads take the direct path (:mod:`uwlpd.recordings.cdr`); CameraInfo and anything
else go through the generic ``mcap_ros2`` decoder.
"""

from __future__ import annotations

import struct
from collections import defaultdict
from collections.abc import Mapping
from typing import Any

from uwlpd.errors import CorruptRecordingError
from uwlpd.meta.trial import CameraModel
from uwlpd.recordings.base import Recording, camera_from_k, choose_streams, read_sidecar
from uwlpd.recordings.cdr import ImageHeader, parse_ros2_compressed, parse_ros2_image
from uwlpd.recordings.decode import COMPRESSED, IMAGE, IMAGE_TYPES, candidate, decode_stream
from uwlpd.recordings.info import cameras_by_namespace

CAMERA_INFO = "sensor_msgs/msg/CameraInfo"


def read_mcap(path: str, overrides: Mapping[str, str | None]) -> Recording:
    """Read a ROS 2 MCAP file into a :class:`Recording`.

    Raises:
        NoImageStreamsError, RecordingError, CorruptRecordingError, UnsupportedEncodingError.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    images: dict[str, list[ImageHeader]] = defaultdict(list)
    types: dict[str, str] = {}
    infos: dict[str, Any] = {}
    try:
        with open(path, "rb") as fh:
            reader = make_reader(fh)
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                name = schema.name if schema is not None else ""
                if name in IMAGE_TYPES:
                    parse = parse_ros2_compressed if name == COMPRESSED else parse_ros2_image
                    images[channel.topic].append(parse(message.data, f"{path} topic {channel.topic}"))
                    types[channel.topic] = name
                elif name == CAMERA_INFO and channel.topic not in infos:
                    infos[channel.topic] = _decode_info(schema, channel, message.data)
    except (McapError, struct.error, EOFError, ValueError, OSError) as exc:
        raise CorruptRecordingError(f"{path}: not a readable MCAP file (truncated or corrupt: {exc})") from None
    cands = [candidate(t, types[t], msgs[0]) for t, msgs in images.items()]
    chosen = choose_streams(cands, overrides, path)
    streams = {role: decode_stream(role, t, types[t], images[t], path) for role, t in chosen.items()}
    return Recording(path, "mcap", streams, cameras_by_namespace(chosen, _models(infos)), read_sidecar(path))


def _decode_info(schema: Any, channel: Any, data: bytes) -> Any:
    from mcap_ros2.decoder import DecoderFactory

    decoder = DecoderFactory().decoder_for(channel.message_encoding, schema)
    return decoder(data) if decoder is not None else None


def _models(infos: Mapping[str, Any]) -> dict[str, CameraModel]:
    out = {}
    for topic, msg in infos.items():
        if msg is not None and msg.width and msg.height:
            out[topic] = camera_from_k(msg.width, msg.height, list(msg.k), list(msg.d))
    return out


__all__ = ["IMAGE", "read_mcap"]
