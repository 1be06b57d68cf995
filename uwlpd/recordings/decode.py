"""From image messages gathered by topic to decoded :class:`ImageStream` objects.

Both file readers (MCAP and ROS 1 bag) hand every image-like message to one
:class:`ImageTopics`; it parses what it can read, describes every topic by its first message,
chooses the streams and decodes them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from uwlpd.meta.trial import CameraModel
from uwlpd.recordings.base import ROLES, ImageStream, Recording, sort_by_stamp, stack_frames
from uwlpd.recordings.cdr import (
    ImageHeader,
    parse_ros1_compressed,
    parse_ros1_image,
    parse_ros2_compressed,
    parse_ros2_image,
)
from uwlpd.recordings.choose import StreamCandidate, choose_streams
from uwlpd.recordings.compressed import DEFAULT_MAX_IMAGE_PIXELS, codec_of, compressed_image, unsupported_format
from uwlpd.recordings.images import convert, raw_image, role_of_encoding, role_of_format, unsupported_encoding
from uwlpd.recordings.info import cameras_by_namespace
from uwlpd.recordings.msgtypes import CDR, COMPRESSED, IMAGE, ROS1, short_type, unsupported_message

PARSERS: dict[tuple[str, str], Callable[[Any, str], ImageHeader]] = {
    (CDR, IMAGE): parse_ros2_image,
    (CDR, COMPRESSED): parse_ros2_compressed,
    (ROS1, IMAGE): parse_ros1_image,
    (ROS1, COMPRESSED): parse_ros1_compressed,
}
"""Direct parser by (message encoding, message type)."""


@dataclass
class _Topic:
    msgtype: str
    message_encoding: str
    problem: str | None
    messages: list[ImageHeader] = field(default_factory=list)


class ImageTopics:
    """The image-like messages of one recording by topic, gathered while a reader walks it.

    Args:
        where: the recording's path, for messages.
        max_image_pixels: the decoded-size limit of compressed images, px.
    """

    def __init__(self, where: str, max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS) -> None:
        self.where = where
        self.max_image_pixels = max_image_pixels
        self._topics: dict[str, _Topic] = {}

    def add(self, topic: str, msgtype: str, message_encoding: str, data: Any) -> None:
        """Take one message of an image-like type (already normalized, see ``msgtypes``)."""
        entry = self._topics.get(topic)
        if entry is None:
            problem = unsupported_message(msgtype, message_encoding)
            entry = self._topics[topic] = _Topic(msgtype, message_encoding, problem)
        if entry.problem is None and (message_encoding, msgtype) == (entry.message_encoding, entry.msgtype):
            entry.messages.append(PARSERS[message_encoding, msgtype](data, f"{self.where} topic {topic}"))

    def candidates(self) -> list[StreamCandidate]:
        """Every image-like topic, described by its first message."""
        return [_candidate(t, e) for t, e in self._topics.items() if e.problem is not None or e.messages]

    def recording(
        self, fmt: str, overrides: Mapping[str, str | None], models: Mapping[str, CameraModel | None],
        sidecar: dict[str, Any] | None,
    ) -> Recording:
        """Choose and decode the streams; ``models`` are CameraInfo models by their topic."""
        chosen, unused = choose_streams(self.candidates(), overrides, self.where)
        streams = {}
        for role in ROLES:
            if role in chosen:
                entry = self._topics[chosen[role]]
                streams[role] = decode_stream(role, chosen[role], entry.msgtype, entry.messages, self.where,
                                              self.max_image_pixels)
        return Recording(self.where, fmt, streams, cameras_by_namespace(chosen, models), sidecar, unused)


def _candidate(topic: str, entry: _Topic) -> StreamCandidate:
    if entry.problem is not None:
        return StreamCandidate(topic, f"{entry.msgtype}, message encoding {entry.message_encoding}", None,
                               entry.problem)
    first = entry.messages[0]
    if entry.msgtype == COMPRESSED:
        known = codec_of(first.encoding, first.data) is not None
        return StreamCandidate(topic, f"{short_type(entry.msgtype)} {first.encoding!r}",
                               role_of_format(first.encoding) if known else None,
                               None if known else unsupported_format(first.encoding))
    role = role_of_encoding(first.encoding)
    return StreamCandidate(topic, f"{short_type(entry.msgtype)} {first.encoding}", role,
                           None if role else unsupported_encoding(first.encoding))


def decode_stream(role: str, topic: str, msgtype: str, messages: Sequence[ImageHeader], where: str,
                  max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS) -> ImageStream:
    """Decode every message of one topic into frames of the dataset's dtype for ``role``.

    Compressed images declaring more than ``max_image_pixels`` are refused before decoding.
    """
    at = f"{where} topic {topic}"
    frames = []
    source = ""  # the decoded dtype of the first frame: 8-bit thermal has no temperature
    for msg in messages:
        if msgtype == COMPRESSED:
            image = compressed_image(msg.data, msg.encoding, at, max_image_pixels)
        else:
            image = raw_image(msg.data, msg.height, msg.width, msg.encoding, msg.step, msg.bigendian, at)
        source = source or str(image.dtype)
        frames.append(convert(role, image, "rgb8" if msgtype == COMPRESSED else msg.encoding))
    stamps, ordered = sort_by_stamp([m.stamp_ns for m in messages], frames)
    return ImageStream(role, topic, messages[0].encoding if messages else "", stamps, stack_frames(ordered, at),
                       source or None)
