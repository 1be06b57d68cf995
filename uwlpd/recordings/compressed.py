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

from uwlpd.errors import ImageTooLargeError, UnsupportedEncodingError
from uwlpd.recordings.image_size import declared_size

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

DEFAULT_MAX_IMAGE_PIXELS = 4096 * 4096
"""Largest decoded image, px (16.8 MP): twice a 4K UHD frame (3840x2160), eight times 1080p and 55
times the 640x480 cameras of the rigs; one such frame decodes to at most 128 MiB (16-bit RGBA).
``open_recording(max_image_pixels=...)`` and ``--max-image-pixels`` raise it."""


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


def compressed_image(data: Any, fmt: str, where: str, max_pixels: int = DEFAULT_MAX_IMAGE_PIXELS) -> np.ndarray:
    """Decode a CompressedImage payload to an RGB(A) or single-channel image of its bit depth.

    ``32FC1; compressedDepth`` comes out as float32 metres (de-quantised), every other
    ``compressedDepth`` as the stored 16-bit values. The size in the image's header is checked
    against ``max_pixels`` before anything is decoded.

    Raises:
        ImageTooLargeError: the header declares more than ``max_pixels`` pixels.
        UnsupportedEncodingError: no supported codec, a header without a size, or the bytes do
            not decode.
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
    check_declared_size(buffer, codec, fmt, where, max_pixels)
    image = _decode(buffer, codec, fmt, where)
    if image.shape[0] * image.shape[1] > max_pixels:  # a decoder that reads past the first header
        raise ImageTooLargeError(_too_large(where, codec, image.shape[1], image.shape[0], max_pixels))
    if quantization is not None:  # 32FC1 compressedDepth stores q = A / depth_m + B
        q = image.astype(np.float32)
        depth_a, depth_b = quantization
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(q > 0, np.float32(depth_a) / (q - np.float32(depth_b)), np.float32(0.0)).astype(np.float32)
    return image


def check_declared_size(buffer: np.ndarray, codec: str, fmt: str, where: str, max_pixels: int) -> None:
    """Refuse an image whose header declares more than ``max_pixels`` pixels, before decoding it.

    Raises:
        ImageTooLargeError: too many pixels. UnsupportedEncodingError: no size in the header.
    """
    size = declared_size(buffer.tobytes() if buffer.size <= 1 << 16 else buffer[: 1 << 16].tobytes(), codec)
    if size is None and buffer.size > 1 << 16:  # a header behind large metadata (JPEG APPn, TIFF IFD)
        size = declared_size(buffer.tobytes(), codec)
    if size is None:
        raise UnsupportedEncodingError(
            f"{where}: compressed image of format {fmt!r} ({codec}) has no readable size in its header"
        )
    width, height = size
    if width * height > max_pixels:
        raise ImageTooLargeError(_too_large(where, codec, width, height, max_pixels))


def _too_large(where: str, codec: str, width: int, height: int, max_pixels: int) -> str:
    return (
        f"{where}: a {codec} image of {width}x{height} ({width * height:,} pixels) is larger than the "
        f"decoded-size limit of {max_pixels:,} pixels; it is not decoded (a damaged or hostile file?). If the "
        "recording is trusted, raise the limit with --max-image-pixels (open_recording(max_image_pixels=...))"
    )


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
