"""Folder captures: ``color/``, ``depth/``, ``thermal/`` image files (any of them) and ``timestamps.csv``.

``timestamps.csv`` has a header and one row ``stream,index,stamp_ns,path`` per frame, ``path``
relative to the folder. Color is png or jpg (8-bit, stored BGR by image writers), depth a
16-bit png in millimetres, thermal a 16-bit tiff or png.
"""

from __future__ import annotations

import csv
import os
from collections import defaultdict
from collections.abc import Mapping

import numpy as np

from uwlpd.errors import (
    CorruptRecordingError,
    ImageTooLargeError,
    NoImageStreamsError,
    RecordingError,
    UnsupportedEncodingError,
)
from uwlpd.recordings.base import (
    ROLES,
    ImageStream,
    Recording,
    UnusedTopic,
    read_sidecar,
    sort_by_stamp,
    stack_frames,
)
from uwlpd.recordings.compressed import DEFAULT_MAX_IMAGE_PIXELS, compressed_image
from uwlpd.recordings.images import convert

TIMESTAMPS = "timestamps.csv"
FIELDS = ["stream", "index", "stamp_ns", "path"]


def is_folder_capture(path: str) -> bool:
    """Whether ``path`` is a folder capture (a directory with ``timestamps.csv``)."""
    return os.path.isdir(path) and os.path.isfile(os.path.join(path, TIMESTAMPS))


def read_folder(path: str, overrides: Mapping[str, str | None],
                max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS) -> Recording:
    """Read the streams of a folder capture that exist (any of color, depth, thermal).

    A role reads the stream of its own name, or the one ``overrides`` names
    (``{"color": "rgb"}``); every other stream of ``timestamps.csv`` is listed as unused.

    Raises:
        NoImageStreamsError: ``timestamps.csv`` lists no frames.
        RecordingError: an override names no stream, or no stream has a role.
        CorruptRecordingError: a bad table, a missing image, a path leaving the folder.
        ImageTooLargeError: an image file whose header declares more than ``max_image_pixels``.
    """
    rows = _rows(path)
    if not rows:
        raise NoImageStreamsError(f"{path}: {TIMESTAMPS} lists no frames")
    streams_listed = ", ".join(sorted(rows))
    chosen = {role: name for role in ROLES if (name := overrides.get(role))}
    for name in chosen.values():
        if name not in rows:
            raise RecordingError(f"{path}: no frames of stream {name!r} in {TIMESTAMPS}; streams: {streams_listed}")
    for role in ROLES:
        if role not in chosen and role in rows and role not in chosen.values():
            chosen[role] = role
    if not chosen:
        raise RecordingError(
            f"{path}: no stream of {TIMESTAMPS} is named color, depth or thermal (streams: {streams_listed}); "
            "name them with --color-topic, --depth-topic or --thermal-topic"
        )
    unused = tuple(
        UnusedTopic(name, f"{TIMESTAMPS} stream", f"not a role name; read it as one with --color-topic {name}, ...")
        for name in sorted(rows) if name not in chosen.values()
    )
    streams = {role: _read_stream(path, role, chosen[role], rows[chosen[role]], max_image_pixels)
               for role in ROLES if role in chosen}
    return Recording(path, "folder", streams, {}, read_sidecar(path), unused)


def _rows(path: str) -> dict[str, list[tuple[int, str]]]:
    table = os.path.join(path, TIMESTAMPS)
    out: dict[str, list[tuple[int, str]]] = defaultdict(list)
    with open(table, encoding="utf-8", newline="") as fh:
        reader = csv.DictReader(fh)
        if reader.fieldnames is None or any(f not in reader.fieldnames for f in FIELDS):
            raise CorruptRecordingError(f"{table}: expected the columns {','.join(FIELDS)}")
        for row in reader:
            line = reader.line_num
            if not row.get("stream") or not row.get("path"):
                raise CorruptRecordingError(f"{table} line {line}: a row needs a stream and a path")
            try:
                out[row["stream"]].append((int(row["stamp_ns"]), row["path"]))
            except (TypeError, ValueError):
                raise CorruptRecordingError(
                    f"{table} line {line}: stamp_ns {row['stamp_ns']!r} is not an integer"
                ) from None
    return out


def _read_stream(root: str, role: str, name: str, entries: list[tuple[int, str]],
                 max_image_pixels: int) -> ImageStream:
    frames = []
    source = ""  # the decoded dtype of the first frame: 8-bit thermal has no temperature
    for _stamp, rel in entries:
        full = os.path.normpath(os.path.join(root, rel))
        if not full.startswith(os.path.normpath(root) + os.sep):
            raise CorruptRecordingError(f"{root}/{TIMESTAMPS}: path {rel!r} leaves the capture folder")
        image = _read_image(full, max_image_pixels)
        source = source or str(image.dtype)
        frames.append(convert(role, np.asarray(image), "rgb8"))
    stamps, ordered = sort_by_stamp([s for s, _ in entries], frames)
    ext = os.path.splitext(entries[0][1])[1].lstrip(".")
    return ImageStream(role, name, ext, stamps, stack_frames(ordered, f"{root} stream {name}"), source or None)


def _read_image(path: str, max_image_pixels: int) -> np.ndarray:
    """An image file decoded like ``cv2.imread(IMREAD_UNCHANGED)``, RGB(A), its header size checked first."""
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError:
        raise CorruptRecordingError(f"{path}: missing or not a readable image") from None
    try:
        return compressed_image(data, "", path, max_image_pixels)
    except ImageTooLargeError:
        raise
    except UnsupportedEncodingError:
        raise CorruptRecordingError(f"{path}: missing or not a readable image") from None
