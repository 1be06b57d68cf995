"""Matching CameraInfo topics to the image streams they describe."""

from __future__ import annotations

from collections.abc import Mapping

from uwlpd.meta.trial import CameraModel


def namespace(topic: str) -> str:
    """``/camera/color/image_raw`` -> ``/camera/color``."""
    return topic.rsplit("/", 1)[0]


def cameras_by_namespace(
    chosen: Mapping[str, str], models: Mapping[str, CameraModel]
) -> dict[str, CameraModel]:
    """Camera model per role (``color``, ``thermal``) from CameraInfo in the image's namespace.

    Depth is registered to color, so it has no model of its own.
    """
    by_ns = {namespace(topic): model for topic, model in models.items()}
    out = {}
    for role in ("color", "thermal"):
        topic = chosen.get(role)
        if topic is not None and namespace(topic) in by_ns:
            out[role] = by_ns[namespace(topic)]
    return out
