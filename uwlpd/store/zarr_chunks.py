"""The inner-chunk codecs of a Zarr v3 shard that :mod:`uwlpd.store.zarr_direct` reads and writes
itself: ``bytes`` alone, ``bytes`` + ``blosc`` and ``bytes`` + ``zstd``, each optionally
followed by ``crc32c``, which uwlpd writes so that a damaged chunk is an error, not wrong data."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import crc32c
import numcodecs
import numpy as np
from numcodecs import blosc
from zarr.codecs import BloscCodec, BytesCodec, Crc32cCodec, ZstdCodec

from uwlpd.store.color_codecs import image_chunk_codec

CRC_NBYTES = 4
"""Size of a crc32c."""

BLOSC_HEADER = 16
BLOSC_MEMCPYED = 0x02
"""Blosc header size and the flag of a buffer stored as a plain copy."""

PLAIN_BELOW_RATIO = 1.5
"""Blosc chunks that compress less than this are written as plain copies (see
:meth:`BloscChunkCodec.encode`): saving under a third of the bytes is not worth decoding
every frame (lz4 on JPEG-decoded camera color: 1.2-1.3x, 3x slower frame reads)."""


class ChunkCodec(Protocol):
    """Bytes <-> one inner chunk, for the compressors this module understands."""

    def encode(self, chunks: Sequence[np.ndarray]) -> list[tuple[Any, ...]]:
        """The stored bytes of each C-contiguous chunk, as buffers to write one after another."""

    def decode_into(self, data: memoryview, out: np.ndarray) -> None:
        """Decode stored ``data`` into the C-contiguous ``out``; raise ``ValueError`` on a size mismatch."""

    def plain_prefix(self, nbytes: int, out: np.ndarray) -> int | None:
        """If ``nbytes`` stored bytes can be a plain copy of ``out``'s bytes, the length of the
        header before them (0: none); ``None`` when they cannot."""

    def is_plain(self, prefix: bytes | bytearray, nbytes: int, out: np.ndarray) -> bool:
        """Whether the chunk read with that header is the plain copy now in ``out``."""


class RawCodec:
    """Inner codecs ``bytes`` only: the chunk is stored as its little-endian bytes."""

    def encode(self, chunks: Sequence[np.ndarray]) -> list[tuple[Any, ...]]:
        return [(chunk.data.cast("B"),) for chunk in chunks]

    def decode_into(self, data: memoryview, out: np.ndarray) -> None:
        if len(data) != out.nbytes:
            raise ValueError(f"stored chunk has {len(data)} bytes, expected {out.nbytes}")
        out.data.cast("B")[:] = data

    def plain_prefix(self, nbytes: int, out: np.ndarray) -> int | None:
        return 0 if nbytes == out.nbytes else None

    def is_plain(self, prefix: bytes | bytearray, nbytes: int, out: np.ndarray) -> bool:
        return True


class BloscChunkCodec:
    """Inner codecs ``bytes`` + ``blosc`` (numcodecs' contextual, thread-safe API)."""

    def __init__(self, codec: BloscCodec) -> None:
        shuffle = {"noshuffle": 0, "shuffle": 1, "bitshuffle": 2}[codec.shuffle.value]
        self._blosc = numcodecs.Blosc(cname=codec.cname.value, clevel=codec.clevel, shuffle=shuffle,
                                      blocksize=codec.blocksize, typesize=codec.typesize)

    def encode(self, chunks: Sequence[np.ndarray]) -> list[tuple[Any, ...]]:
        """Blosc-compress a shard's chunks, or store them as plain copies where that does not pay.

        The first chunk is compressed. If blosc keeps it as a plain copy (header + bytes, flag
        ``BLOSC_MEMCPYED``) or shrinks it less than :data:`PLAIN_BELOW_RATIO`, it and the
        following chunks of the same size are stored as plain copies without trying: valid
        blosc that any blosc decoder reads, and that the direct reader
        (:mod:`uwlpd.store.zarr_reads`) reads into the output with no decoding. Camera color
        is such a case (lz4 saves 0-25 % at a third of the read speed); clean renders compress.
        """
        out: list[tuple[Any, ...]] = []
        plain_header: bytes | None = None
        for chunk in chunks:
            if plain_header is None or chunk.nbytes != _stored_nbytes(plain_header):
                data = self._blosc.encode(chunk)
                if len(data) * PLAIN_BELOW_RATIO <= chunk.nbytes:
                    out.append((data,))
                    plain_header = None
                    continue
                plain_header = _plain_header(data, chunk.nbytes)
            out.append((plain_header, chunk.data.cast("B")))
        return out

    def decode_into(self, data: memoryview, out: np.ndarray) -> None:
        nbytes = int.from_bytes(data[4:8], "little") if len(data) >= BLOSC_HEADER else -1
        if nbytes != out.nbytes:
            raise ValueError(f"blosc chunk holds {nbytes} bytes, expected {out.nbytes}")
        blosc.decompress(data, out)  # what Blosc.decode runs, without its buffer checks (4 us a call)

    def plain_prefix(self, nbytes: int, out: np.ndarray) -> int | None:
        """Blosc stores an incompressible buffer as its 16-byte header followed by the bytes
        unchanged (flag ``BLOSC_MEMCPYED``), as it does for camera color with lz4."""
        return BLOSC_HEADER if nbytes == out.nbytes + BLOSC_HEADER else None

    def is_plain(self, prefix: bytes | bytearray, nbytes: int, out: np.ndarray) -> bool:
        stored = int.from_bytes(prefix[4:8], "little")
        compressed = int.from_bytes(prefix[12:16], "little")
        return bool(prefix[2] & BLOSC_MEMCPYED) and stored == out.nbytes and compressed == nbytes


def _stored_nbytes(header: bytes) -> int:
    return int.from_bytes(header[4:8], "little")


def _plain_header(compressed: bytes, nbytes: int) -> bytes:
    """The header blosc writes when it stores ``nbytes`` as a plain copy, made from the header
    of its compressed output (version, codec, flags, type and block size kept)."""
    header = bytearray(compressed[:BLOSC_HEADER])
    header[2] |= BLOSC_MEMCPYED
    header[12:16] = (nbytes + BLOSC_HEADER).to_bytes(4, "little")
    return bytes(header)


class ZstdChunkCodec:
    """Inner codecs ``bytes`` + ``zstd``."""

    def __init__(self, codec: ZstdCodec) -> None:
        self._zstd = numcodecs.Zstd(level=codec.level, checksum=codec.checksum)

    def encode(self, chunks: Sequence[np.ndarray]) -> list[tuple[Any, ...]]:
        return [(self._zstd.encode(chunk),) for chunk in chunks]

    def decode_into(self, data: memoryview, out: np.ndarray) -> None:
        nbytes = zstd_content_size(data)
        if nbytes is None:
            decoded = self._zstd.decode(data)
            RawCodec().decode_into(memoryview(decoded).cast("B"), out)
            return
        if nbytes != out.nbytes:
            raise ValueError(f"zstd frame holds {nbytes} bytes, expected {out.nbytes}")
        self._zstd.decode(data, out=out)

    def plain_prefix(self, nbytes: int, out: np.ndarray) -> int | None:
        return None

    def is_plain(self, prefix: bytes | bytearray, nbytes: int, out: np.ndarray) -> bool:
        return False


def zstd_content_size(data: memoryview) -> int | None:
    """The decompressed size in the header of a zstd frame, ``None`` if it is not recorded.

    Raises:
        ValueError: ``data`` does not start with a zstd frame.
    """
    if len(data) < 6 or bytes(data[:4]) != b"\x28\xb5\x2f\xfd":
        raise ValueError("not a zstd frame")
    descriptor = data[4]
    fcs_flag, single_segment, dict_flag = descriptor >> 6, (descriptor >> 5) & 1, descriptor & 3
    pos = 5 + (0 if single_segment else 1) + (0, 1, 2, 4)[dict_flag]
    size = (1 if single_segment else 0, 2, 4, 8)[fcs_flag]
    if size == 0:
        return None
    value = int.from_bytes(data[pos:pos + size], "little")
    return value + 256 if size == 2 else value



def little_bytes(codec: object) -> bool:
    return isinstance(codec, BytesCodec) and (codec.endian is None or codec.endian.value == "little")


class StoredChunks:
    """How the inner chunks of one array are stored: a compressor, and whether each chunk ends
    with the little-endian crc32c of the bytes before it (Zarr's ``crc32c`` codec).

    Args:
        codec: the compressor (or none). checksum: chunks end with their crc32c.
    """

    def __init__(self, codec: ChunkCodec, checksum: bool) -> None:
        self.codec, self.checksum = codec, checksum

    def encode(self, chunks: Sequence[np.ndarray]) -> list[tuple[Any, ...]]:
        """The stored bytes of each C-contiguous chunk, as buffers to write one after another."""
        parts = self.codec.encode(chunks)
        if not self.checksum:
            return parts
        out = []
        for buffers in parts:
            crc = 0
            for buffer in buffers:
                crc = crc32c.crc32c(buffer, crc)  # hardware crc32c, the GIL released for large buffers
            out.append((*buffers, crc.to_bytes(CRC_NBYTES, "little")))
        return out

    def decode_into(self, data: memoryview, out: np.ndarray) -> None:
        """Check and decode one chunk's stored ``data`` into ``out``.

        Raises:
            ValueError: the checksum does not match, or the chunk does not decode to ``out``'s size.
        """
        if self.checksum:
            if len(data) < CRC_NBYTES:
                raise ValueError(f"a checksummed chunk of {len(data)} bytes")
            _check_crc(crc32c.crc32c(data[:-CRC_NBYTES]), data[-CRC_NBYTES:])
            data = data[:-CRC_NBYTES]
        self.codec.decode_into(data, out)

    def plain_parts(self, nbytes: int, out: np.ndarray) -> tuple[bytearray, bytearray] | None:
        """Buffers for the bytes around a chunk of ``nbytes`` stored bytes that may be a plain copy
        of ``out``'s bytes: its header and its crc32c (each possibly empty); ``None`` when it cannot
        be one. A read scatters the chunk into ``header, out, crc``; :meth:`check_plain` then says
        whether it was."""
        tail = CRC_NBYTES if self.checksum else 0
        skip = self.codec.plain_prefix(nbytes - tail, out)
        if skip is None:
            return None
        return bytearray(skip), bytearray(tail)

    def check_plain(self, header: bytearray, crc: bytearray, nbytes: int, out: np.ndarray) -> bool:
        """Whether the chunk scattered into ``header, out, crc`` (see :meth:`plain_parts`) was a
        plain copy, ``out`` now holding its bytes; if not, the caller decodes ``header + out + crc``.

        Raises:
            ValueError: it was, and its checksum does not match.
        """
        if not self.codec.is_plain(header, nbytes - len(crc), out):
            return False
        if self.checksum:
            _check_crc(crc32c.crc32c(out.data.cast("B"), crc32c.crc32c(header)), crc)
        return True


def _check_crc(computed: int, stored: bytes | bytearray | memoryview) -> None:
    if computed != int.from_bytes(stored, "little"):
        raise ValueError(f"its crc32c {int.from_bytes(stored, 'little'):08x} does not match the data ({computed:08x})")


def stored_chunks(codecs: Sequence[object], dtype: np.dtype[Any]) -> StoredChunks | None:
    """How chunks with these inner codecs are stored: ``bytes`` (little-endian), optionally one
    ``blosc`` or ``zstd``, or one per-frame image codec (:mod:`uwlpd.store.color_codecs`),
    optionally ``crc32c`` last; ``None`` for anything else."""
    checksum = bool(codecs) and isinstance(codecs[-1], Crc32cCodec)
    codecs = list(codecs[:-1] if checksum else codecs)
    image = image_chunk_codec(codecs[0]) if len(codecs) == 1 else None
    if image is not None:  # uwlpd.jpeg, uwlpd.jpegxl: one image file per frame
        return StoredChunks(image, checksum)
    if not codecs or not little_bytes(codecs[0]) or len(codecs) > 2:
        return None
    if dtype.itemsize > 1 and getattr(codecs[0], "endian", None) is None:
        return None
    if len(codecs) == 1:
        return StoredChunks(RawCodec(), checksum)
    compressor = codecs[1]
    if isinstance(compressor, BloscCodec):
        return StoredChunks(BloscChunkCodec(compressor), checksum)
    if isinstance(compressor, ZstdCodec):
        return StoredChunks(ZstdChunkCodec(compressor), checksum)
    return None
