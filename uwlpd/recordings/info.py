"""CameraInfo messages: camera models from them, and matching them to the image streams."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from functools import cache
from typing import Any

from uwlpd.errors import CorruptRecordingError, UwlpdError
from uwlpd.meta.trial import CameraModel
from uwlpd.recordings.base import camera_from_k
from uwlpd.recordings.msgtypes import CAMERA_INFO


@cache
def _ros1_store() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC)


def decode_ros1_info(data: bytes | memoryview) -> Any:
    """A ROS 1 serialized ``sensor_msgs/CameraInfo`` (fields ``K``, ``D``), decoded by rosbags."""
    return _ros1_store().deserialize_ros1(bytes(data), CAMERA_INFO)


def model_of_info(msg: Any) -> CameraModel | None:
    """The camera model of a decoded CameraInfo (ROS 1 ``K``/``D`` or ROS 2 ``k``/``d``).

    ``None`` for a message that is missing or uncalibrated (width or height 0).
    """
    if msg is None or not msg.width or not msg.height:
        return None
    k = getattr(msg, "K", None)
    d = getattr(msg, "D", None)
    return camera_from_k(msg.width, msg.height, list(msg.k if k is None else k), list(msg.d if d is None else d))


def checked_model(where: str, decode: Callable[..., Any], *args: Any) -> CameraModel | None:
    """:func:`model_of_info` of ``decode(*args)``; a message that does not decode or holds impossible
    values (a focal length <= 0) is a :class:`CorruptRecordingError` naming ``where``."""
    try:
        return model_of_info(decode(*args))
    except UwlpdError:
        raise
    except Exception as exc:  # the message (and in an MCAP its schema text) come from the file
        raise CorruptRecordingError(f"{where}: CameraInfo does not decode ({type(exc).__name__}: {exc})") from None


def namespace(topic: str) -> str:
    """``/camera/color/image_raw`` -> ``/camera/color``."""
    return topic.rsplit("/", 1)[0]


def cameras_by_namespace(
    chosen: Mapping[str, str], models: Mapping[str, CameraModel | None]
) -> dict[str, CameraModel]:
    """Camera model per role (``color``, ``thermal``) from CameraInfo in the image's namespace.

    Depth is registered to color, so it has no model of its own.
    """
    by_ns = {namespace(topic): model for topic, model in models.items() if model is not None}
    out = {}
    for role in ("color", "thermal"):
        topic = chosen.get(role)
        if topic is not None and namespace(topic) in by_ns:
            out[role] = by_ns[namespace(topic)]
    return out
