"""MCAP recordings: ROS 2 (message encoding ``cdr``) and ROS 1 converted to MCAP (``ros1``).

The file is read front to back, to its footer and closing magic, with every checksum it carries
checked: each chunk's CRC-32 of its uncompressed records and, where the writer stored one, the
CRC-32 of the whole data section. A chunk is decompressed into at most the size it declares,
and no chunk may declare more than :data:`MAX_CHUNK_BYTES`.

Image payloads take the direct path (:mod:`uwlpd.recordings.cdr`) for either encoding;
CameraInfo goes through the generic ``mcap_ros2`` decoder (cdr) or rosbags (ros1). Image
topics in other encodings (json, protobuf, flatbuffer, ...) are listed with why they are not
read.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import IO, Any

from isal.isal_zlib import crc32  # zlib's CRC-32, ~3x faster (uwlpd.store.checksum)

from uwlpd.errors import CorruptRecordingError
from uwlpd.meta.trial import CameraModel
from uwlpd.recordings.base import Recording, read_sidecar
from uwlpd.recordings.compressed import DEFAULT_MAX_IMAGE_PIXELS
from uwlpd.recordings.decode import ImageTopics
from uwlpd.recordings.info import checked_model, decode_ros1_info
from uwlpd.recordings.msgtypes import CAMERA_INFO, CDR, IMAGE, ROS1, is_image_like, normalize_msgtype

MAX_CHUNK_BYTES = 1 << 30
"""Largest uncompressed chunk, bytes (1 GiB; writers use 1-8 MiB chunks, and one chunk holds at
least one whole message, e.g. a raw 16-bit RGBA frame at the image limit, 128 MiB)."""


def read_mcap(path: str, overrides: Mapping[str, str | None],
              max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS) -> Recording:
    """Read an MCAP file into a :class:`Recording` of the streams it holds.

    Raises:
        NoImageStreamsError, RecordingError, UnsupportedEncodingError, ImageTooLargeError,
        CorruptRecordingError (truncated, a checksum that does not match, bad record structure).
    """
    topics = ImageTopics(path, max_image_pixels)
    models: dict[str, CameraModel | None] = {}
    try:
        with open(path, "rb") as fh:
            for schema, channel, message in iter_messages(fh, path):
                msgtype = normalize_msgtype(schema.name) if schema is not None else ""
                if is_image_like(msgtype):
                    topics.add(channel.topic, msgtype, channel.message_encoding, message.data)
                elif msgtype == CAMERA_INFO and channel.topic not in models:
                    models[channel.topic] = checked_model(f"{path} topic {channel.topic}", _decode_info, schema,
                                                          channel.message_encoding, message.data)
    except OSError as exc:
        raise CorruptRecordingError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    return topics.recording("mcap", overrides, models, read_sidecar(path))


def iter_messages(fh: IO[bytes], where: str) -> Iterator[tuple[Any, Any, Any]]:
    """``(schema, channel, message)`` of every message, in file order, checksums checked.

    Raises:
        CorruptRecordingError: naming ``where`` and what is wrong.
    """
    from mcap.records import Channel, Chunk, Message, Schema

    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    for number, record in enumerate(_records(fh, where)):
        inner = _chunk_records(record, number, where) if isinstance(record, Chunk) else [record]
        for item in inner:
            if isinstance(item, Schema):
                schemas[item.id] = item
            elif isinstance(item, Channel):
                channels[item.id] = item
            elif isinstance(item, Message):
                channel = channels.get(item.channel_id)
                if channel is None or (channel.schema_id != 0 and channel.schema_id not in schemas):
                    raise CorruptRecordingError(
                        f"{where}: a message on channel {item.channel_id}, which no Channel or Schema record "
                        "before it defines (damaged file)"
                    )
                yield schemas.get(channel.schema_id), channel, item


def _records(fh: IO[bytes], where: str) -> Iterator[Any]:
    """The top-level records, to the footer and closing magic; chunks are not opened.

    The data section's CRC is computed (over every byte read) only when the file stores one.
    """
    from mcap.stream_reader import StreamReader

    records = StreamReader(fh, emit_chunks=True, validate_crcs=_has_data_crc(fh)).records
    while True:
        try:
            record = next(records)
        except StopIteration:
            return
        except Exception as exc:  # any failure of the parser on these bytes: a damaged file
            raise _corrupt(where, exc) from None
        yield record


_FOOTER_BYTES = 1 + 8 + 8 + 8 + 4 + 8  # opcode, length, summary start, summary offset start, summary crc; magic
_DATA_END_BYTES = 1 + 8 + 4  # opcode, length, data section crc
_DATA_END = 0x0F


def _has_data_crc(fh: IO[bytes]) -> bool:
    """Whether the DataEnd record (found from the footer) holds a data-section CRC; ``True`` when
    it cannot be found, so a damaged file is read the careful way. Leaves ``fh`` at the start."""
    import struct

    try:
        size = fh.seek(0, 2)
        fh.seek(size - _FOOTER_BYTES)
        summary_start = struct.unpack("<Q", fh.read(_FOOTER_BYTES)[9:17])[0]
        end = summary_start or size - _FOOTER_BYTES
        fh.seek(end - _DATA_END_BYTES)
        opcode, length, crc = struct.unpack("<BQI", fh.read(_DATA_END_BYTES))
        return not (opcode == _DATA_END and length == 4 and crc == 0)
    except (OSError, ValueError, struct.error):
        return True
    finally:
        fh.seek(0)


def _chunk_records(chunk: Any, number: int, where: str) -> list[Any]:
    """The records of a chunk, decompressed within its declared size and its CRC checked."""
    from mcap.records import Chunk
    from mcap.stream_reader import breakup_chunk

    at = f"{where}: record {number} ({f'a {chunk.compression}' if chunk.compression else 'an uncompressed'} chunk)"
    if chunk.uncompressed_size > MAX_CHUNK_BYTES:
        raise CorruptRecordingError(f"{at} declares {chunk.uncompressed_size:,} bytes uncompressed; the limit is "
                                    f"{MAX_CHUNK_BYTES:,} (damaged file)")
    data = _decompress(chunk, at)
    if chunk.uncompressed_crc != 0 and crc32(data) != chunk.uncompressed_crc:
        raise CorruptRecordingError(f"{at}: CRC-32 mismatch, the chunk's bytes are damaged; re-copy the recording")
    plain = Chunk(compression="", data=data, message_start_time=chunk.message_start_time,
                  message_end_time=chunk.message_end_time, uncompressed_crc=0, uncompressed_size=len(data))
    try:
        return breakup_chunk(plain)
    except Exception as exc:
        raise _corrupt(at, exc) from None


def _decompress(chunk: Any, at: str) -> bytes:
    """A chunk's records, never more than the ``uncompressed_size`` it declares."""
    limit = int(chunk.uncompressed_size)
    try:
        if chunk.compression == "":
            data = bytes(chunk.data)
        elif chunk.compression == "zstd":
            import zstandard

            reader = zstandard.ZstdDecompressor().stream_reader(chunk.data)
            parts: list[bytes] = []
            while (got := sum(map(len, parts))) <= limit and (part := reader.read(min(1 << 24, limit + 1 - got))):
                parts.append(part)
            data = b"".join(parts)
        elif chunk.compression == "lz4":
            import lz4.frame

            data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=limit + 1)
        else:
            raise ValueError(f"unknown compression {chunk.compression!r}")
    except Exception as exc:
        raise _corrupt(at, exc) from None
    if len(data) != limit:
        raise CorruptRecordingError(f"{at}: decompresses to {len(data):,} bytes, not the {limit:,} it declares "
                                    "(damaged file)")
    return data


def _corrupt(where: str, exc: Exception) -> CorruptRecordingError:
    what = "checksum mismatch" if type(exc).__name__ == "CRCValidationError" else type(exc).__name__
    return CorruptRecordingError(f"{where}: not a readable MCAP file (truncated or corrupt: {what}: {exc})")


def _decode_info(schema: Any, message_encoding: str, data: bytes) -> Any:
    """A decoded CameraInfo, or ``None`` in an encoding other than cdr and ros1."""
    if message_encoding == ROS1:
        return decode_ros1_info(data)
    if message_encoding != CDR:
        return None
    from mcap_ros2.decoder import DecoderFactory

    decoder = DecoderFactory().decoder_for(message_encoding, schema)
    return decoder(data) if decoder is not None else None


__all__ = ["IMAGE", "MAX_CHUNK_BYTES", "iter_messages", "read_mcap"]
