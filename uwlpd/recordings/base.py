"""What every recording reader returns: image streams by role, camera models, sidecar metadata."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import yaml

from uwlpd.errors import MetadataError, NoImageStreamsError, RecordingError, StreamShapeError
from uwlpd.meta.trial import CameraModel

ROLES = ("color", "depth", "thermal")
SIDECAR = "trial.yaml"

_NAME_HINTS = {
    "color": ("color", "rgb", "image_color"),
    "depth": ("depth",),
    "thermal": ("thermal", "lwir", "infrared", "flir", "ir/"),
}


@dataclass
class ImageStream:
    """One camera stream, decoded.

    Attributes:
        role: ``"color"``, ``"depth"`` or ``"thermal"``.
        topic: topic (or folder) it came from.
        encoding: encoding as recorded (``rgb8``, ``16UC1``, ``png``, ...).
        stamps_ns: (N,) int64 sensor stamps, ns since the epoch, increasing.
        frames: (N, H, W, 3) uint8 RGB, (N, H, W) uint16 mm, or (N, h, w) uint16 counts.
        source_dtype: dtype of the images as decoded, before conversion (``"uint8"`` for 8-bit
            thermal images, whose counts carry no temperature); ``None`` where not known.
    """

    role: str
    topic: str
    encoding: str
    stamps_ns: np.ndarray
    frames: np.ndarray
    source_dtype: str | None = None

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])


@dataclass
class Recording:
    """A raw robot capture: its three image streams, camera models and sidecar metadata."""

    path: str
    format: str
    streams: dict[str, ImageStream]
    cameras: dict[str, CameraModel] = field(default_factory=dict)
    sidecar: dict[str, Any] | None = None

    @property
    def color(self) -> ImageStream:
        return self.streams["color"]

    @property
    def depth(self) -> ImageStream:
        return self.streams["depth"]

    @property
    def thermal(self) -> ImageStream:
        return self.streams["thermal"]


@dataclass(frozen=True)
class StreamCandidate:
    """An image topic found in a recording, before decoding."""

    topic: str
    msgtype: str
    role: str | None
    encoding: str


def choose_streams(
    candidates: Sequence[StreamCandidate], overrides: Mapping[str, str | None], where: str
) -> dict[str, str]:
    """Pick the topic of each role: override, else the only candidate, else a name hint.

    Raises:
        NoImageStreamsError: no image topics at all.
        RecordingError: a role has no candidate, an override names no image topic, or the
            choice is ambiguous (the message lists the candidates and the override option).
    """
    if not candidates:
        raise NoImageStreamsError(
            f"{where}: no image streams (no sensor_msgs/Image or CompressedImage messages)"
        )
    topics = {c.topic: c for c in candidates}
    chosen: dict[str, str] = {}
    for role in ROLES:
        override = overrides.get(role)
        if override:
            if override not in topics:
                raise RecordingError(
                    f"{where}: --{role}-topic {override!r} is not an image topic; image topics: "
                    + ", ".join(sorted(topics))
                )
            chosen[role] = override
            continue
        chosen[role] = _pick(role, candidates, set(chosen.values()), where)
    return chosen


def _pick(role: str, candidates: Sequence[StreamCandidate], taken: set[str], where: str) -> str:
    free = [c for c in candidates if c.topic not in taken]
    matching = [c for c in free if c.role == role]
    if len(matching) > 1:
        hinted = [c for c in matching if any(h in c.topic.lower() for h in _NAME_HINTS[role])]
        matching = hinted if len(hinted) == 1 else matching
    if len(matching) == 1:
        return matching[0].topic
    listing = ", ".join(f"{c.topic} ({c.encoding})" for c in candidates)
    if not matching:
        raise RecordingError(f"{where}: no {role} image stream found; image topics: {listing}")
    raise RecordingError(
        f"{where}: several {role} image streams ({', '.join(c.topic for c in matching)}); "
        f"choose one with --{role}-topic"
    )


def stack_frames(frames: list[np.ndarray], where: str) -> np.ndarray:
    """Stack frames of one stream, raising :class:`StreamShapeError` if their size changes."""
    if not frames:
        raise RecordingError(f"{where}: stream has no frames")
    first = frames[0].shape
    for index, frame in enumerate(frames):
        if frame.shape != first:
            raise StreamShapeError(
                f"{where}: frame {index} is {_size(frame.shape)} but the stream started at {_size(first)}; "
                "frame sizes must not change within a stream"
            )
    return np.stack(frames)


def _size(shape: tuple[int, ...]) -> str:
    return f"{shape[1]}x{shape[0]}" + (f"x{shape[2]}" if len(shape) > 2 else "")


def sort_by_stamp(stamps_ns: list[int], frames: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
    """Order frames by stamp and drop exact duplicate stamps (a re-sent frame)."""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    order = np.argsort(stamps, kind="stable")
    stamps = stamps[order]
    keep = np.concatenate([[True], np.diff(stamps) > 0]) if stamps.size else np.zeros(0, bool)
    return stamps[keep], [frames[i] for i, k in zip(order, keep, strict=True) if k]


def read_sidecar(recording_path: str) -> dict[str, Any] | None:
    """The TrialMeta sidecar of a recording as a mapping, or ``None`` if there is none.

    Looked for as ``trial.yaml`` inside a folder capture, and as ``<stem>.yaml`` or
    ``trial.yaml`` beside a recording file.
    """
    if os.path.isdir(recording_path):
        candidates = [os.path.join(recording_path, SIDECAR)]
    else:
        base = os.path.dirname(recording_path)
        stem = os.path.splitext(os.path.basename(recording_path))[0]
        candidates = [os.path.join(base, f"{stem}.yaml"), os.path.join(base, SIDECAR)]
    for candidate in candidates:
        if not os.path.isfile(candidate):
            continue
        try:
            with open(candidate, encoding="utf-8") as fh:
                data = yaml.safe_load(fh)
        except yaml.YAMLError as exc:
            raise MetadataError(f"{candidate}: not valid YAML ({exc})") from None
        if not isinstance(data, dict):
            raise MetadataError(f"{candidate}: expected a mapping of TrialMeta fields")
        return data
    return None


def camera_from_k(width: int, height: int, k: Sequence[float], d: Sequence[float]) -> CameraModel:
    """A :class:`CameraModel` from a CameraInfo's size, 3x3 ``K`` (row-major) and ``D``."""
    return CameraModel(width=int(width), height=int(height), fx=float(k[0]), fy=float(k[4]),
                       cx=float(k[2]), cy=float(k[5]), distortion=[float(x) for x in d])
