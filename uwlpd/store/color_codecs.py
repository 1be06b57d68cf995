"""Per-frame image codecs for the color array: JPEG and JPEG XL (libjpeg-turbo and libjxl via imagecodecs).

Each frame (one inner chunk of a shard, ``(1, H, W, 3)`` uint8) is stored as one standard JPEG or
JPEG XL file, followed by the chunk's crc32c like every uwlpd chunk. Two layers use the same
encode/decode functions:

* Zarr v3 codecs (:class:`JpegCodec` ``uwlpd.jpeg``, :class:`JpegXlCodec` ``uwlpd.jpegxl``), array ->
  bytes codecs inside ``sharding_indexed``, so plain zarr-python reads the arrays. They are registered
  with zarr when this module is imported, and through the ``zarr.codecs`` entry points of the installed
  package (so ``pip install uwlpd`` alone lets ``zarr.open_array(...)[i]`` decode them).
* :class:`ImageChunkCodec`, the chunk codec of the direct shard reader and writer
  (:mod:`uwlpd.store.zarr_chunks`), which decodes straight into the output array.

imagecodecs was chosen over OpenCV, simplejpeg and PyTurboJPEG by ``tools/bench_jpeg_bindings.py`` on the
PrimeSense frames: the fastest encode and decode, the GIL released for the whole call (so shard threads
run in parallel), decoding into a given array, JPEG XL in the same package, and already a dependency.
Both codecs keep RGB order: JPEG converts to YCbCr with 4:2:0 chroma inside the file, as cameras do.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Self

import numpy as np
from zarr.abc.codec import ArrayBytesCodec
from zarr.core.buffer import Buffer, NDBuffer
from zarr.core.common import JSON, parse_named_configuration
from zarr.registry import register_codec

from uwlpd.errors import ColorCodecError
from uwlpd.meta.color_codec import LOSSLESS_QUALITY, ColorCodec

if TYPE_CHECKING:
    from zarr.core.array_spec import ArraySpec as ZarrArraySpec

JPEG_NAME = "uwlpd.jpeg"
JPEGXL_NAME = "uwlpd.jpegxl"
JPEG_SUBSAMPLING = "420"
"""Chroma subsampling of stored JPEG frames (what camera JPEG uses; 4:4:4 costs ~1.5x the bytes)."""
JPEGXL_EFFORT_LOSSLESS = 1
"""libjxl effort of lossless frames: 3.3x on the PrimeSense frames at ~3 ms a frame; effort 3 gives
3.7x at 30x the encode time (docs/benchmarks.md)."""
JPEGXL_EFFORT_LOSSY = 3
"""libjxl effort of lossy frames."""


def _imagecodecs() -> Any:
    import imagecodecs  # a dependency of uwlpd; imported on first use (it loads many codec libraries)

    return imagecodecs


# --- frames ----------------------------------------------------------------------------------


def encode_frame(frame: np.ndarray, kind: str, quality: int, effort: int | None = None) -> bytes:
    """One ``(H, W, 3)`` or ``(H, W)`` uint8 frame as a JPEG (``kind="jpeg"``) or JPEG XL file.

    JPEG XL quality 100 is its lossless mode.
    """
    ic = _imagecodecs()
    frame = np.ascontiguousarray(frame)
    if kind == "jpeg":
        return bytes(ic.jpeg8_encode(frame, level=quality, subsampling=JPEG_SUBSAMPLING))
    if kind == "jpegxl":
        if quality >= LOSSLESS_QUALITY:
            return bytes(ic.jpegxl_encode(frame, lossless=True, effort=effort or JPEGXL_EFFORT_LOSSLESS))
        return bytes(ic.jpegxl_encode(frame, level=quality, effort=effort or JPEGXL_EFFORT_LOSSY))
    raise ColorCodecError(f"no per-frame image codec {kind!r} (jpeg, jpegxl)")


def decode_frame_into(data: bytes | memoryview, kind: str, out: np.ndarray) -> None:
    """Decode one stored frame into ``out`` (``(H, W, 3)`` or ``(H, W)`` uint8, C-contiguous).

    Raises:
        ValueError: the bytes do not decode, or decode to another shape.
    """
    ic = _imagecodecs()
    decode = ic.jpeg8_decode if kind == "jpeg" else ic.jpegxl_decode
    try:
        decode(data, out=out)
    except RuntimeError as exc:  # imagecodecs' Jpeg8Error, JpegxlError
        raise ValueError(f"{kind} frame does not decode ({exc})") from None


def _frame_view(chunk: np.ndarray) -> np.ndarray:
    """The one frame of a chunk ``(1, H, W[, C])`` as ``(H, W[, C])`` (a view)."""
    if chunk.ndim < 3 or chunk.shape[0] != 1 or chunk.dtype != np.uint8 or (chunk.ndim == 4 and chunk.shape[3] != 3):
        raise ValueError(f"an image chunk is one uint8 frame (1, H, W) or (1, H, W, 3), not {chunk.dtype} "
                         f"{chunk.shape}")
    frame: np.ndarray = chunk[0]
    return frame


# --- the direct reader's chunk codec -------------------------------------------------------------


class ImageChunkCodec:
    """Inner codec ``uwlpd.jpeg`` or ``uwlpd.jpegxl`` for :mod:`uwlpd.store.zarr_chunks` (a ``ChunkCodec``)."""

    def __init__(self, kind: str, quality: int, effort: int | None = None) -> None:
        self.kind, self.quality, self.effort = kind, quality, effort

    def encode(self, chunks: Sequence[np.ndarray]) -> list[tuple[Any, ...]]:
        return [(encode_frame(_frame_view(chunk), self.kind, self.quality, self.effort),) for chunk in chunks]

    def decode_into(self, data: memoryview, out: np.ndarray) -> None:
        decode_frame_into(data, self.kind, _frame_view(out))

    def plain_prefix(self, nbytes: int, out: np.ndarray) -> int | None:
        return None

    def is_plain(self, prefix: bytes | bytearray, nbytes: int, out: np.ndarray) -> bool:
        return False


def image_chunk_codec(codec: object) -> ImageChunkCodec | None:
    """The direct-path codec of a zarr inner array -> bytes codec, ``None`` if it is not one of ours."""
    if isinstance(codec, JpegCodec):
        return ImageChunkCodec("jpeg", codec.quality)
    if isinstance(codec, JpegXlCodec):
        return ImageChunkCodec("jpegxl", codec.quality, codec.effort)
    return None


# --- Zarr v3 codecs ---------------------------------------------------------------------------


class _ImageCodec(ArrayBytesCodec):
    """One uint8 frame per chunk <-> one image file."""

    is_fixed_size = False
    kind = ""
    quality: int

    def validate(self, *, shape: tuple[int, ...], dtype: Any, chunk_grid: Any) -> None:
        native = dtype.to_native_dtype() if hasattr(dtype, "to_native_dtype") else np.dtype(dtype)
        if np.dtype(native) != np.uint8:
            raise ValueError(f"{self.kind} stores uint8 frames, not {native}")

    def _encode(self, chunk: np.ndarray) -> bytes:
        raise NotImplementedError

    async def _decode_single(self, chunk_bytes: Buffer, chunk_spec: ZarrArraySpec) -> NDBuffer:
        out = np.empty(chunk_spec.shape, dtype=np.uint8)
        decode_frame_into(chunk_bytes.as_numpy_array().tobytes(), self.kind, _frame_view(out))
        return chunk_spec.prototype.nd_buffer.from_ndarray_like(out)  # type: ignore[arg-type]

    async def _encode_single(self, chunk_array: NDBuffer, chunk_spec: ZarrArraySpec) -> Buffer | None:
        data = self._encode(np.ascontiguousarray(chunk_array.as_numpy_array()))
        return chunk_spec.prototype.buffer.from_bytes(data)

    def compute_encoded_size(self, input_byte_length: int, chunk_spec: ZarrArraySpec) -> int:
        raise NotImplementedError(f"{self.kind} frames have no fixed size")


@dataclass(frozen=True)
class JpegCodec(_ImageCodec):
    """Zarr v3 codec ``uwlpd.jpeg``: each chunk, one uint8 frame, is a baseline JPEG (4:2:0).

    Configuration: ``{"quality": 1-100}``.
    """

    quality: int = 95
    kind = "jpeg"

    def __init__(self, *, quality: int = 95) -> None:
        object.__setattr__(self, "quality", int(quality))

    @classmethod
    def from_dict(cls, data: dict[str, JSON]) -> Self:
        _, config = parse_named_configuration(data, JPEG_NAME, require_configuration=False)
        return cls(**(config or {}))  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, JSON]:
        return {"name": JPEG_NAME, "configuration": {"quality": self.quality}}

    def _encode(self, chunk: np.ndarray) -> bytes:
        return encode_frame(_frame_view(chunk), "jpeg", self.quality)


@dataclass(frozen=True)
class JpegXlCodec(_ImageCodec):
    """Zarr v3 codec ``uwlpd.jpegxl``: each chunk, one uint8 frame, is a JPEG XL file.

    Configuration: ``{"quality": 1-100 (100: lossless), "effort": 1-9}``.
    """

    quality: int = LOSSLESS_QUALITY
    effort: int = JPEGXL_EFFORT_LOSSLESS
    kind = "jpegxl"

    def __init__(self, *, quality: int = LOSSLESS_QUALITY, effort: int | None = None) -> None:
        lossless = int(quality) >= LOSSLESS_QUALITY
        object.__setattr__(self, "quality", int(quality))
        object.__setattr__(self, "effort", int(effort or (JPEGXL_EFFORT_LOSSLESS if lossless else JPEGXL_EFFORT_LOSSY)))

    @classmethod
    def from_dict(cls, data: dict[str, JSON]) -> Self:
        _, config = parse_named_configuration(data, JPEGXL_NAME, require_configuration=False)
        return cls(**(config or {}))  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, JSON]:
        return {"name": JPEGXL_NAME, "configuration": {"quality": self.quality, "effort": self.effort}}

    def _encode(self, chunk: np.ndarray) -> bytes:
        return encode_frame(_frame_view(chunk), "jpegxl", self.quality, self.effort)


def zarr_serializer(codec: ColorCodec) -> ArrayBytesCodec:
    """The Zarr v3 array -> bytes codec that stores color with ``codec`` (a per-frame image codec).

    Raises:
        ColorCodecError: ``codec`` is not stored per frame (``lossless`` uses blosc; ``video`` is not a
            store codec).
    """
    if codec.kind == "jpeg":
        return JpegCodec(quality=codec.quality or 95)
    if codec.kind == "jpegxl":
        return JpegXlCodec(quality=codec.quality or LOSSLESS_QUALITY)
    raise ColorCodecError(f"color codec {codec} is not a per-frame image codec")


register_codec(JPEG_NAME, JpegCodec)
register_codec(JPEGXL_NAME, JpegXlCodec)
