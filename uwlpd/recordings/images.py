"""Turning image message payloads into arrays of the dataset's dtypes and units.

Color becomes (H, W, 3) uint8 RGB, depth (H, W) uint16 millimetres, thermal (h, w) uint16
counts. Raw payloads are viewed with ``np.frombuffer`` (no copy) wherever the layout allows.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uwlpd.errors import UnsupportedEncodingError

COLOR_ENCODINGS = ("rgb8", "bgr8", "rgba8", "bgra8", "mono8")
DEPTH_ENCODINGS = ("16UC1", "32FC1")
THERMAL_ENCODINGS = ("mono16",)
RAW_ENCODINGS = COLOR_ENCODINGS + DEPTH_ENCODINGS + THERMAL_ENCODINGS

_CHANNELS = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1, "16UC1": 1, "32FC1": 1, "mono16": 1}
_DTYPES = {"16UC1": np.uint16, "mono16": np.uint16, "32FC1": np.float32}


def role_of_encoding(encoding: str) -> str | None:
    """``"color"``, ``"depth"`` or ``"thermal"`` for a raw encoding, ``None`` if unknown."""
    if encoding in COLOR_ENCODINGS:
        return "color"
    if encoding in DEPTH_ENCODINGS:
        return "depth"
    if encoding in THERMAL_ENCODINGS:
        return "thermal"
    return None


def unsupported_encoding(encoding: str) -> str:
    """The message for a raw Image encoding uwlpd does not read."""
    return f"image encoding {encoding!r} is not supported; supported: {', '.join(RAW_ENCODINGS)}"


def role_of_format(fmt: str) -> str:
    """The role of a ``CompressedImage`` by its ``format`` string (image_transport style)."""
    low = fmt.lower()
    if "compresseddepth" in low or "16uc1" in low or "32fc1" in low:
        return "depth"
    if "mono16" in low:
        return "thermal"
    return "color"


def raw_image(
    data: Any, height: int, width: int, encoding: str, step: int, bigendian: bool, where: str
) -> np.ndarray:
    """View a raw ``sensor_msgs/Image`` payload as an array of its encoding (no conversion).

    Args:
        data: the payload (bytes or memoryview), ``step * height`` bytes or more.
        height, width: image size, px. encoding: ROS encoding. step: row length, bytes.
        bigendian: the payload's byte order. where: the file and topic, for messages.
    """
    if encoding not in _CHANNELS:
        raise UnsupportedEncodingError(f"{where}: {unsupported_encoding(encoding)}")
    dtype = np.dtype(_DTYPES.get(encoding, np.uint8))
    if bigendian and dtype.itemsize > 1:
        dtype = dtype.newbyteorder(">")
    channels = _CHANNELS[encoding]
    row = width * channels * dtype.itemsize
    if step < row or len(data) < step * height:
        raise UnsupportedEncodingError(
            f"{where}: {encoding} {width}x{height} needs {row * height} bytes with step >= {row}, got "
            f"{len(data)} bytes with step {step}"
        )
    flat = np.frombuffer(data, dtype=np.uint8, count=step * height)
    rows = flat.reshape(height, step)
    if step != row:
        rows = np.ascontiguousarray(rows[:, :row])
    image = rows.view(dtype).reshape(height, width, channels)
    return image[..., 0] if channels == 1 else image


def to_color(image: np.ndarray, encoding: str) -> np.ndarray:
    """(H, W, 3) uint8 RGB from an rgb8/bgr8/rgba8/bgra8/mono8 (or decoded) image."""
    if image.ndim == 2:
        return np.repeat(image[..., None], 3, axis=2).astype(np.uint8, copy=False)
    if encoding.startswith("bgr"):
        return np.ascontiguousarray(image[..., 2::-1])
    return image[..., :3]


def to_depth_mm(image: np.ndarray) -> np.ndarray:
    """(H, W) uint16 millimetres from 16UC1 (mm) or 32FC1 (m); NaN, inf and <= 0 become 0."""
    if image.dtype.kind == "f":
        metres = np.where(np.isfinite(image) & (image > 0), image, 0.0)
        return np.clip(np.rint(metres * 1000.0), 0, 65535).astype(np.uint16)
    return image.astype(np.uint16, copy=False)


def to_thermal(image: np.ndarray) -> np.ndarray:
    """(h, w) uint16 counts from a mono16 (or mono8) image."""
    if image.ndim == 3:
        image = image[..., 0]
    return image.astype(np.uint16, copy=False)


def convert(role: str, image: np.ndarray, encoding: str) -> np.ndarray:
    """Convert a decoded image to the dataset's dtype and units for its ``role``."""
    if role == "color":
        return to_color(image, encoding)
    if role == "depth":
        return to_depth_mm(image)
    return to_thermal(image)
