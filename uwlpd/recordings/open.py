"""``open_recording``: pick the reader by suffix and content."""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping

from uwlpd.errors import RecordingError, RecordingNotFoundError
from uwlpd.recordings.base import Recording
from uwlpd.recordings.compressed import DEFAULT_MAX_IMAGE_PIXELS
from uwlpd.recordings.folder import is_folder_capture, read_folder
from uwlpd.recordings.mcap import read_mcap
from uwlpd.recordings.rosbag1 import read_rosbag1

Reader = Callable[[str, Mapping[str, str | None], int], Recording]
"""``reader(path, overrides, max_image_pixels)``."""

READERS: dict[str, Reader] = {".mcap": read_mcap, ".bag": read_rosbag1, "dir": read_folder}
"""Reader by file suffix; ``"dir"`` for folder captures."""

_MAGIC = {b"\x89MCAP": ".mcap", b"#ROSBAG V2.0": ".bag"}


def find_recording_file(path: str) -> str:
    """A trial directory holding one ``.mcap`` or ``.bag`` file resolves to that file."""
    if os.path.isdir(path) and not is_folder_capture(path):
        files = sorted(f for f in os.listdir(path) if f.endswith(tuple(k for k in READERS if k != "dir")))
        if len(files) == 1:
            return os.path.join(path, files[0])
        if len(files) > 1:
            raise RecordingError(f"{path}: several recordings ({', '.join(files)}); name one")
    return path


def reader_for(path: str) -> Reader:
    """The reader for ``path``, by suffix, else by the file's first bytes."""
    if is_folder_capture(path):
        return READERS["dir"]
    if os.path.isdir(path):
        raise RecordingError(f"{path}: a directory without timestamps.csv, .mcap or .bag is not a recording")
    if not os.path.isfile(path):
        raise RecordingNotFoundError(f"{path}: no such recording")
    suffix = os.path.splitext(path)[1].lower()
    if suffix in READERS:
        return READERS[suffix]
    with open(path, "rb") as fh:
        head = fh.read(16)
    for magic, kind in _MAGIC.items():
        if head.startswith(magic):
            return READERS[kind]
    raise RecordingError(f"{path}: not a recording uwlpd reads (ROS 2 .mcap, ROS 1 .bag, or a folder capture)")


def open_recording(
    path: str | os.PathLike[str], *, color_topic: str | None = None, depth_topic: str | None = None,
    thermal_topic: str | None = None, max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS,
) -> Recording:
    """Read a raw recording (MCAP, ROS 1 bag or folder capture) into a :class:`Recording`.

    Streams are found by message type and encoding; the ``*_topic`` arguments override
    the choice (for a folder capture, they name the stream in ``timestamps.csv``).
    ``max_image_pixels`` is the decoded-size limit of compressed images and image files: one
    whose header declares more pixels is an :class:`~uwlpd.errors.ImageTooLargeError`, raised
    before it is decoded (default :data:`~uwlpd.recordings.compressed.DEFAULT_MAX_IMAGE_PIXELS`).
    """
    if max_image_pixels < 1:
        raise RecordingError(f"max_image_pixels must be a positive number of pixels, not {max_image_pixels}")
    resolved = find_recording_file(os.fspath(path))
    overrides = {"color": color_topic, "depth": depth_topic, "thermal": thermal_topic}
    return reader_for(resolved)(resolved, overrides, max_image_pixels)
