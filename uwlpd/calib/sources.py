"""Where calibration frames come from: a board recording, or a folder of image pairs.

A folder of pairs is either flat (``color07.png`` + ``thermal07.tiff``, or ``left07`` + ``right07``,
optionally ``depth07.png``) or holds subfolders ``visible/`` (or ``color/``) and ``thermal/`` (and
optionally ``depth/``) whose images pair by file name stem. Images of any size and 8 or 16 bits.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import cv2
import numpy as np

from uwlpd.errors import CalibrationError
from uwlpd.meta.trial import CameraModel
from uwlpd.recordings.compressed import DEFAULT_MAX_IMAGE_PIXELS
from uwlpd.recordings.folder import is_folder_capture
from uwlpd.recordings.open import open_recording
from uwlpd.recordings.sync import frame_period_ns, nearest

PAIR_PREFIXES = (("color", "thermal"), ("left", "right"))
COLOR_DIRS = ("visible", "color", "rgb")
"""Subfolder names of a folder of pairs holding the color (visible) images."""
THERMAL_DIRS = ("thermal", "ir", "lwir")
"""... and the thermal images."""
DEPTH_DIR = "depth"
"""File name prefixes of a folder of pairs: ``color07.png`` + ``thermal07.tiff``, or left/right."""
DEPTH_PREFIX = "depth"
"""Optional third image of a pair: ``depth07.png``, uint16 mm registered to color."""

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
_IMAGE = re.compile(r"^(?P<prefix>[A-Za-z]+)[_-]?(?P<key>\w*?)\.(png|jpe?g|tiff?|bmp)$", re.IGNORECASE)


@dataclass(frozen=True)
class BoardFrame:
    """One calibration view: a color image and the thermal image taken with it.

    Attributes:
        name: frame name for reports (file key or ``frame_0042``).
        color: (H, W, 3) uint8 RGB or (H, W) uint8 gray.
        thermal: (h, w) uint16 counts or uint8 gray.
        depth: (H, W) uint16 mm registered to color (0 = no reading), or ``None``.
        thorough: search every detector (a photo meant as a board view) rather than pre-filter
            with the cheap one (a recording's frame, which may show no board).
        color_camera, thermal_camera: the recording's CameraInfo models, when it has them.
    """

    name: str
    color: np.ndarray
    thermal: np.ndarray
    depth: np.ndarray | None = None
    thorough: bool = True
    color_camera: CameraModel | None = None
    thermal_camera: CameraModel | None = None


def is_pair_folder(path: str) -> bool:
    """Whether ``path`` is a directory of color/thermal (or left/right) image pairs."""
    return os.path.isdir(path) and bool(_pairs(path))


Pair = tuple[str, str, str, str | None]
"""(key, color path, thermal path, depth path or None), paths relative to the folder."""


def _pairs(path: str) -> list[Pair]:
    return _subfolder_pairs(path) or _flat_pairs(path)


def _flat_pairs(path: str) -> list[Pair]:
    files: dict[tuple[str, str], str] = {}
    for name in sorted(os.listdir(path)):
        match = _IMAGE.match(name)
        if match:
            files[(match["prefix"].lower(), match["key"])] = name
    for color_prefix, thermal_prefix in PAIR_PREFIXES:
        keys = sorted(k for p, k in files if p == color_prefix and (thermal_prefix, k) in files)
        if keys:
            return [(k, files[(color_prefix, k)], files[(thermal_prefix, k)], files.get((DEPTH_PREFIX, k)))
                    for k in keys]
    return []


def _images_by_stem(folder: str) -> dict[str, str]:
    if not os.path.isdir(folder):
        return {}
    return {os.path.splitext(n)[0]: n for n in sorted(os.listdir(folder))
            if n.lower().endswith(IMAGE_SUFFIXES) and not n.startswith(".")}


def _subfolder(path: str, names: tuple[str, ...]) -> str | None:
    entries = {e.lower(): e for e in os.listdir(path) if os.path.isdir(os.path.join(path, e))}
    return next((entries[n] for n in names if n in entries), None)


def _subfolder_pairs(path: str) -> list[Pair]:
    color_dir, thermal_dir = _subfolder(path, COLOR_DIRS), _subfolder(path, THERMAL_DIRS)
    if color_dir is None or thermal_dir is None:
        return []
    colors, thermals = _images_by_stem(os.path.join(path, color_dir)), _images_by_stem(os.path.join(path, thermal_dir))
    depth_dir = _subfolder(path, (DEPTH_DIR,))
    depths = _images_by_stem(os.path.join(path, depth_dir)) if depth_dir else {}
    return [(stem, os.path.join(color_dir, colors[stem]), os.path.join(thermal_dir, thermals[stem]),
             os.path.join(depth_dir, depths[stem]) if depth_dir and stem in depths else None)
            for stem in sorted(colors) if stem in thermals]


def describe_folder(path: str) -> str:
    """What a folder that holds no pairs holds instead, and the names expected (for errors)."""
    entries = sorted(os.listdir(path))
    shown = ", ".join(entries[:12]) + (f", ... ({len(entries)} entries)" if len(entries) > 12 else "") or "nothing"
    color_dir, thermal_dir = _subfolder(path, COLOR_DIRS), _subfolder(path, THERMAL_DIRS)
    detail = ""
    if color_dir and thermal_dir:
        colors = _images_by_stem(os.path.join(path, color_dir))
        thermals = _images_by_stem(os.path.join(path, thermal_dir))
        detail = (f"; {color_dir}/ has {len(colors)} images and {thermal_dir}/ {len(thermals)}, "
                  "but no file name stem is in both")
    return (
        f"{path}: no image pairs; expected subfolders {'/ or '.join(COLOR_DIRS)}/ and {'/ or '.join(THERMAL_DIRS)}/ "
        "with images paired by file name, or files color<key>.<ext> + thermal<key>.<ext> (or left<key> + "
        f"right<key>); found: {shown}{detail}"
    )


def frames_from_folder(path: str) -> Iterator[BoardFrame]:
    """Image pairs of a folder, matched by key (``left07`` + ``right07``) or file name stem."""
    pairs = _pairs(path)
    if not pairs:
        raise CalibrationError(describe_folder(path))
    for key, color_name, thermal_name, depth_name in pairs:
        color = cv2.imread(os.path.join(path, color_name), cv2.IMREAD_UNCHANGED)
        thermal = cv2.imread(os.path.join(path, thermal_name), cv2.IMREAD_UNCHANGED)
        if color is None or thermal is None:
            bad = color_name if color is None else thermal_name
            raise CalibrationError(f"{os.path.join(path, bad)}: not a readable image")
        depth = None if depth_name is None else _read_depth(os.path.join(path, depth_name), color.shape[:2])
        if color.ndim == 3:
            color = cv2.cvtColor(color, cv2.COLOR_BGRA2RGB if color.shape[2] == 4 else cv2.COLOR_BGR2RGB)
        if thermal.ndim == 3:
            thermal = cv2.cvtColor(thermal, cv2.COLOR_BGRA2GRAY if thermal.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
        yield BoardFrame(key or color_name, color, thermal, depth)


def _read_depth(path: str, shape: tuple[int, ...]) -> np.ndarray:
    depth = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if depth is None or depth.dtype != np.uint16 or depth.shape != shape:
        raise CalibrationError(f"{path}: a depth image must be a uint16 (mm) image the size of its color image")
    return np.asarray(depth)


def frames_from_recording(path: str, every: int = 1, topics: Mapping[str, str | None] | None = None,
                          max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS) -> Iterator[BoardFrame]:
    """Color frames of a board recording with the nearest thermal and depth frames (within half a
    period; depth ``None`` where none is that near or the recording has no depth stream).

    Args:
        topics: ``{"color": ..., "thermal": ..., "depth": ...}`` topic overrides.
    """
    topics = topics or {}
    rec = open_recording(path, color_topic=topics.get("color"), depth_topic=topics.get("depth"),
                         thermal_topic=topics.get("thermal"), max_image_pixels=max_image_pixels)
    color, thermal = rec.require("color", "thermal")  # depth is optional
    depth = rec.streams.get("depth")
    if depth is not None and depth.frames.shape[1:3] != color.frames.shape[1:3]:
        raise CalibrationError(
            f"{path}: depth frames are {depth.frames.shape[2]}x{depth.frames.shape[1]} but color frames "
            f"{color.frames.shape[2]}x{color.frames.shape[1]}; depth must be registered to color (choose its "
            "stream with --depth-topic)"
        )
    index, residual = nearest(color.stamps_ns, thermal.stamps_ns)
    depth_index, depth_residual = nearest(color.stamps_ns, depth.stamps_ns) if depth is not None else (None, None)
    tolerance = frame_period_ns(color.stamps_ns) // 2 if len(color) > 1 else np.iinfo(np.int64).max
    cameras = {role: rec.cameras.get(role) for role in ("color", "thermal")}
    for i in range(0, len(color), max(1, every)):
        if residual[i] <= tolerance:
            depth_frame = None
            if depth is not None and depth_index is not None and depth_residual is not None:
                depth_frame = depth.frames[depth_index[i]] if depth_residual[i] <= tolerance else None
            yield BoardFrame(f"frame_{i:04d}", color.frames[i], thermal.frames[index[i]], depth_frame, False,
                             cameras["color"], cameras["thermal"])


def board_frames(path: str, every: int = 1, topics: Mapping[str, str | None] | None = None,
                 max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS) -> Iterator[BoardFrame]:
    """Frames of a recording or of a folder of pairs, whichever ``path`` is.

    Raises:
        CalibrationError: a directory that is neither a folder of pairs nor a recording (naming
            what was expected and what it holds).
    """
    if is_pair_folder(path):
        return frames_from_folder(path)
    if os.path.isdir(path) and not is_recording_dir(path):
        raise CalibrationError(describe_folder(path))
    return frames_from_recording(path, every, topics, max_image_pixels)


def is_recording_dir(path: str) -> bool:
    """Whether a directory is a folder capture or holds one recording file."""
    if is_folder_capture(path):
        return True
    return any(name.endswith((".mcap", ".bag")) for name in os.listdir(path))
