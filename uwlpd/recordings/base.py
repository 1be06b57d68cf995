"""What every recording reader returns: image streams by role, camera models, sidecar metadata."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uwlpd.errors import MetadataError, MissingStreamError, RecordingError, StreamShapeError
from uwlpd.meta.safe_yaml import MAX_YAML_BYTES, load_yaml
from uwlpd.meta.trial import CameraModel

ROLES = ("color", "depth", "thermal")
SIDECAR = "trial.yaml"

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


@dataclass(frozen=True)
class UnusedTopic:
    """An image topic (or folder stream) a recording holds but no role was read from.

    Attributes:
        topic: the topic, or the stream name of a folder capture.
        description: what it is (``Image yuv422``, ``CompressedImage 'h264'``,
            ``sensor_msgs/msg/Image, message encoding json``, ``timestamps.csv stream``).
        reason: why it was not used.
    """

    topic: str
    description: str
    reason: str

    def __str__(self) -> str:
        return f"{self.topic} ({self.description}): {self.reason}"


@dataclass
class Recording:
    """A raw robot capture: the image streams found in it, camera models and sidecar metadata.

    ``streams`` holds the roles present (any of color, depth, thermal; at least one).
    ``color``, ``depth`` and ``thermal`` raise :class:`MissingStreamError` for a role that is
    not present; :meth:`require` checks several at once. ``unused`` lists the image topics not
    read, with why.
    """

    path: str
    format: str
    streams: dict[str, ImageStream]
    cameras: dict[str, CameraModel] = field(default_factory=dict)
    sidecar: dict[str, Any] | None = None
    unused: tuple[UnusedTopic, ...] = ()

    @property
    def color(self) -> ImageStream:
        """The color stream; :class:`MissingStreamError` when there is none."""
        return self.stream("color")

    @property
    def depth(self) -> ImageStream:
        """The depth stream; :class:`MissingStreamError` when there is none."""
        return self.stream("depth")

    @property
    def thermal(self) -> ImageStream:
        """The thermal stream; :class:`MissingStreamError` when there is none."""
        return self.stream("thermal")

    def stream(self, role: str) -> ImageStream:
        """The stream of ``role`` (``"color"``, ``"depth"`` or ``"thermal"``).

        Raises:
            MissingStreamError: the recording has no stream of that role.
        """
        (stream,) = self.require(role)
        return stream

    def require(self, *roles: str) -> tuple[ImageStream, ...]:
        """The streams of ``roles``, in that order, after checking that every one is present.

        Raises:
            MissingStreamError: one or more are missing; the message names them, the streams
                present, and every image topic not used with why.
        """
        unknown = [r for r in roles if r not in ROLES]
        if unknown:
            raise RecordingError(f"unknown stream role {unknown[0]!r}; roles: {', '.join(ROLES)}")
        missing = tuple(r for r in roles if r not in self.streams)
        if missing:
            raise MissingStreamError(self._missing_message(missing), missing)
        return tuple(self.streams[r] for r in roles)

    def _missing_message(self, missing: tuple[str, ...]) -> str:
        what = " or ".join(missing)
        present = ", ".join(f"{r} from {s.topic} ({s.encoding})" for r, s in self.streams.items()) or "none"
        unused = "".join(f"\n  - {u}" for u in self.unused) or " none"
        name = "stream" if self.format == "folder" else "topic"
        options = " or ".join(f"--{r}-topic" for r in missing)
        return (
            f"{self.path}: no {what} stream; streams present: {present}; image {name}s not used:{unused}\n"
            f"name the {name} to read with {options}"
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
    ``trial.yaml`` beside a recording file. Read with the limits of :mod:`uwlpd.meta.safe_yaml`
    (size, nesting, string and number lengths, duplicate keys, no aliases).

    Raises:
        MetadataError: naming the file (and line and field where there is one).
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
            with open(candidate, "rb") as fh:
                raw = fh.read(MAX_YAML_BYTES + 1)
        except OSError as exc:
            raise MetadataError(f"{candidate}: cannot be read ({exc.strerror or exc})") from None
        data = load_yaml(raw, candidate)
        if not isinstance(data, dict):
            raise MetadataError(f"{candidate}: expected a mapping of TrialMeta fields")
        return data
    return None


def camera_from_k(width: int, height: int, k: Sequence[float], d: Sequence[float]) -> CameraModel:
    """A :class:`CameraModel` from a CameraInfo's size, 3x3 ``K`` (row-major) and ``D``."""
    return CameraModel(width=int(width), height=int(height), fx=float(k[0]), fy=float(k[4]),
                       cx=float(k[2]), cy=float(k[5]), distortion=[float(x) for x in d])
