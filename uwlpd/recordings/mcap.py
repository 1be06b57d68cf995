"""MCAP recordings: ROS 2 (message encoding ``cdr``) and ROS 1 converted to MCAP (``ros1``).

Image payloads take the direct path (:mod:`uwlpd.recordings.cdr`) for either encoding;
CameraInfo goes through the generic ``mcap_ros2`` decoder (cdr) or rosbags (ros1). Image
topics in other encodings (json, protobuf, flatbuffer, ...) are listed with why they are not
read.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from typing import Any

from uwlpd.errors import CorruptRecordingError
from uwlpd.meta.trial import CameraModel
from uwlpd.recordings.base import Recording, read_sidecar
from uwlpd.recordings.decode import ImageTopics
from uwlpd.recordings.info import decode_ros1_info, model_of_info
from uwlpd.recordings.msgtypes import CAMERA_INFO, CDR, IMAGE, ROS1, is_image_like, normalize_msgtype


def read_mcap(path: str, overrides: Mapping[str, str | None]) -> Recording:
    """Read an MCAP file into a :class:`Recording` of the streams it holds.

    Raises:
        NoImageStreamsError, RecordingError, CorruptRecordingError, UnsupportedEncodingError.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    topics = ImageTopics(path)
    models: dict[str, CameraModel | None] = {}
    try:
        with open(path, "rb") as fh:
            for schema, channel, message in make_reader(fh).iter_messages(log_time_order=False):
                msgtype = normalize_msgtype(schema.name) if schema is not None else ""
                if is_image_like(msgtype):
                    topics.add(channel.topic, msgtype, channel.message_encoding, message.data)
                elif msgtype == CAMERA_INFO and channel.topic not in models:
                    models[channel.topic] = model_of_info(_decode_info(schema, channel.message_encoding, message.data))
    except (McapError, struct.error, EOFError, ValueError, OSError) as exc:
        raise CorruptRecordingError(f"{path}: not a readable MCAP file (truncated or corrupt: {exc})") from None
    return topics.recording("mcap", overrides, models, read_sidecar(path))


def _decode_info(schema: Any, message_encoding: str, data: bytes) -> Any:
    """A decoded CameraInfo, or ``None`` in an encoding other than cdr and ros1."""
    if message_encoding == ROS1:
        return decode_ros1_info(data)
    if message_encoding != CDR:
        return None
    from mcap_ros2.decoder import DecoderFactory

    decoder = DecoderFactory().decoder_for(message_encoding, schema)
    return decoder(data) if decoder is not None else None


__all__ = ["IMAGE", "read_mcap"]
