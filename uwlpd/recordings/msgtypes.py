"""Message type names and message encodings the readers know, spelled in one place.

ROS 1 bags and MCAPs converted from them name types ``sensor_msgs/Image``; ROS 2 names them
``sensor_msgs/msg/Image`` (and IDL ``sensor_msgs::msg::Image``). Every reader passes the name
through :func:`normalize_msgtype` and compares with the ROS 2 names below.
"""

from __future__ import annotations

import re

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
IMAGE_TYPES = (IMAGE, COMPRESSED)

CDR = "cdr"
ROS1 = "ros1"
MESSAGE_ENCODINGS = (CDR, ROS1)
"""Message encodings whose image messages are parsed: ROS 2 CDR and ROS 1 serialization."""


def normalize_msgtype(name: str) -> str:
    """A message type name in its ROS 2 form.

    >>> normalize_msgtype("sensor_msgs/Image"), normalize_msgtype("sensor_msgs::msg::Image")
    ('sensor_msgs/msg/Image', 'sensor_msgs/msg/Image')
    >>> normalize_msgtype("foxglove.RawImage")
    'foxglove.RawImage'
    """
    parts = name.strip().replace("::", "/").split("/")
    if len(parts) == 2 and all(parts):
        parts.insert(1, "msg")
    return "/".join(parts)


def is_image_like(msgtype: str) -> bool:
    """Whether a type looks like an image (its last name part ends in ``Image``).

    True for ``sensor_msgs/msg/Image``, ``sensor_msgs/msg/CompressedImage``,
    ``foxglove.RawImage`` or ``foxglove_msgs/msg/CompressedImage``: such topics are listed with
    why they are not read instead of being ignored.
    """
    return re.split(r"[/.]", msgtype)[-1].lower().endswith("image")


def unsupported_message(msgtype: str, message_encoding: str) -> str | None:
    """Why an image-like topic cannot be read, or ``None`` when its messages are parsed."""
    if message_encoding not in MESSAGE_ENCODINGS:
        return (
            f"message encoding {message_encoding!r} is not read; uwlpd reads the message encodings "
            f"{CDR} (ROS 2) and {ROS1} (ROS 1)"
        )
    if msgtype not in IMAGE_TYPES:
        return f"message type {msgtype} is not read; uwlpd reads {IMAGE} and {COMPRESSED}"
    return None


def short_type(msgtype: str) -> str:
    """``Image`` / ``CompressedImage`` for the two image types, else the full name."""
    return msgtype.rsplit("/", 1)[-1] if msgtype in IMAGE_TYPES else msgtype
