"""``sensor_msgs/CompressedImage`` payloads: which codec they use, and decoding them.

The codec is the first word of the ``format`` string that names one (image_transport writes
``jpeg``, ``png``, ``rgb8; jpeg compressed bgr8``, ``16UC1; compressedDepth png``; foxglove
``webp``, ``avif``); a format that names none (``""``, ``16UC1; compressedDepth``) is told by
the payload's first bytes. png, jpeg, tiff, webp and bmp are decoded with OpenCV, qoi, avif,
jpegxl and jpeg2000 with ``imagecodecs``. Decoded images come out RGB(A) or single channel, in
the bit depth stored.
"""

from __future__ import annotations

import re
import struct
from typing import Any

import cv2
import numpy as np

from uwlpd.errors import UnsupportedEncodingError

OPENCV_CODECS = ("png", "jpeg", "tiff", "webp", "bmp")
IMAGECODECS_CODECS = ("qoi", "avif", "jpegxl", "jpeg2000")
COMPRESSED_CODECS = OPENCV_CODECS + IMAGECODECS_CODECS
"""Every codec a CompressedImage may use."""

_ALIASES = {"jpg": "jpeg", "tif": "tiff", "jxl": "jpegxl", "jp2": "jpeg2000", "j2k": "jpeg2000"}
_MAGIC = (
    (b"\x89PNG\r\n\x1a\n", "png"),
    (b"\xff\xd8\xff", "jpeg"),
    (b"II*\x00", "tiff"),
    (b"MM\x00*", "tiff"),
    (b"qoif", "qoi"),
    (b"BM", "bmp"),
    (b"\xff\x0a", "jpegxl"),
    (b"\x00\x00\x00\x0cJXL ", "jpegxl"),
    (b"\x00\x00\x00\x0cjP  ", "jpeg2000"),
    (b"\xff\x4f\xff\x51", "jpeg2000"),
)
_DECODERS = {"qoi": "qoi_decode", "avif": "avif_decode", "jpegxl": "jpegxl_decode", "jpeg2000": "jpeg2k_decode"}
DEPTH_HEADER_BYTES = 12
"""compressed_depth_image_transport's ConfigHeader before the png: int32 format, 2 float32."""


def is_compressed_depth(fmt: str) -> bool:
    """Whether a format is image_transport's ``compressedDepth`` (a 12-byte header first)."""
    return "compresseddepth" in fmt.lower()


def codec_of(fmt: str, payload: Any) -> str | None:
    """The codec of a CompressedImage by its format string, else its payload's first bytes.

    >>> codec_of("rgb8; jpeg compressed bgr8", b""), codec_of("", b"qoif...")
    ('jpeg', 'qoi')
    >>> codec_of("h264", b"\\x00\\x00\\x00\\x01") is None
    True
    """
    for word in re.findall(r"[a-z0-9]+", fmt.lower()):
        codec = _ALIASES.get(str(word), str(word))
        if codec in COMPRESSED_CODECS:
            return codec
    head = bytes(memoryview(payload)[DEPTH_HEADER_BYTES if is_compressed_depth(fmt) else 0:][:16])
    if head[:4] == b"RIFF" and head[8:12] == b"WEBP":
        return "webp"
    if head[4:12] in (b"ftypavif", b"ftypavis"):
        return "avif"
    found: str | None = next((codec for magic, codec in _MAGIC if head.startswith(magic)), None)
    return found


def unsupported_format(fmt: str) -> str:
    """The message for a CompressedImage format no decoder reads."""
    return f"compressed format {fmt!r} is not supported; supported codecs: {', '.join(COMPRESSED_CODECS)}"


def compressed_image(data: Any, fmt: str, where: str) -> np.ndarray:
    """Decode a CompressedImage payload to an RGB(A) or single-channel image of its bit depth.

    ``32FC1; compressedDepth`` comes out as float32 metres (de-quantised), every other
    ``compressedDepth`` as the stored 16-bit values.

    Raises:
        UnsupportedEncodingError: no supported codec, or the bytes do not decode.
    """
    buffer = np.frombuffer(data, dtype=np.uint8)
    quantization: tuple[float, float] | None = None
    if is_compressed_depth(fmt):
        if len(buffer) < DEPTH_HEADER_BYTES:
            raise UnsupportedEncodingError(f"{where}: compressedDepth payload shorter than its 12-byte header")
        _, depth_a, depth_b = struct.unpack_from("<iff", buffer.tobytes()[:DEPTH_HEADER_BYTES], 0)
        quantization = (depth_a, depth_b) if "32fc1" in fmt.lower() else None
        buffer = buffer[DEPTH_HEADER_BYTES:]
    codec = codec_of(fmt, data)
    if codec is None:
        raise UnsupportedEncodingError(f"{where}: {unsupported_format(fmt)}")
    image = _decode(buffer, codec, fmt, where)
    if quantization is not None:  # 32FC1 compressedDepth stores q = A / depth_m + B
        q = image.astype(np.float32)
        depth_a, depth_b = quantization
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(q > 0, np.float32(depth_a) / (q - np.float32(depth_b)), np.float32(0.0)).astype(np.float32)
    return image


def _decode(buffer: np.ndarray, codec: str, fmt: str, where: str) -> np.ndarray:
    if codec in OPENCV_CODECS:
        image = cv2.imdecode(buffer, cv2.IMREAD_UNCHANGED)
        if image is not None and image.ndim == 3:  # OpenCV's BGR(A) to RGB
            image = cv2.cvtColor(image, cv2.COLOR_BGRA2RGB if image.shape[2] == 4 else cv2.COLOR_BGR2RGB)
    else:
        import imagecodecs

        try:
            image = getattr(imagecodecs, _DECODERS[codec])(buffer.tobytes())
        except Exception:  # imagecodecs raises its own RuntimeError subclass per codec
            image = None
    if image is None:
        raise UnsupportedEncodingError(f"{where}: cannot decode compressed image of format {fmt!r} ({codec})")
    return np.asarray(image)
