"""From parsed image messages of one topic to a decoded :class:`ImageStream`."""

from __future__ import annotations

from collections.abc import Sequence

from uwlpd.recordings.base import ImageStream, StreamCandidate, sort_by_stamp, stack_frames
from uwlpd.recordings.cdr import ImageHeader
from uwlpd.recordings.images import compressed_image, convert, raw_image, role_of_encoding, role_of_format

COMPRESSED = "sensor_msgs/msg/CompressedImage"
IMAGE = "sensor_msgs/msg/Image"
IMAGE_TYPES = (IMAGE, COMPRESSED)


def candidate(topic: str, msgtype: str, first: ImageHeader) -> StreamCandidate:
    """Describe an image topic by its first message."""
    role = role_of_format(first.encoding) if msgtype == COMPRESSED else role_of_encoding(first.encoding)
    return StreamCandidate(topic, msgtype, role, first.encoding)


def decode_stream(role: str, topic: str, msgtype: str, messages: Sequence[ImageHeader], where: str) -> ImageStream:
    """Decode every message of one topic into frames of the dataset's dtype for ``role``."""
    at = f"{where} topic {topic}"
    frames = []
    source = ""  # the decoded dtype of the first frame: 8-bit thermal has no temperature
    for msg in messages:
        if msgtype == COMPRESSED:
            image = compressed_image(msg.data, msg.encoding, at)
        else:
            image = raw_image(msg.data, msg.height, msg.width, msg.encoding, msg.step, msg.bigendian, at)
        source = source or str(image.dtype)
        frames.append(convert(role, image, "rgb8" if msgtype == COMPRESSED else msg.encoding))
    stamps, ordered = sort_by_stamp([m.stamp_ns for m in messages], frames)
    return ImageStream(role, topic, messages[0].encoding if messages else "", stamps, stack_frames(ordered, at),
                       source or None)
