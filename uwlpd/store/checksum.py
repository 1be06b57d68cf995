"""File checksums of commit records: CRC-32 (zlib's polynomial) over a file's bytes.

Not crc32c, on purpose: every chunk and shard index uwlpd writes ends with the crc32c of the
bytes before it, and the crc32c of any message followed by its own crc32c is one constant
(``0x48674bc7``, the CRC's residue), so the crc32c of such a file depends on its chunk sizes
only, not on its contents. A CRC with another polynomial has no such blind spot.

The CRC is computed by ISA-L (``isal.isal_zlib.crc32``, the same values as ``zlib.crc32``), ~3x
faster than zlib's here (12.9 against 4.0 GB/s, the GIL released): every write checksums each
file it writes, and the first read of a shard file in a process checksums all of it.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from typing import Any

from isal.isal_zlib import crc32

ALGORITHM = "crc32"
"""Name recorded with the checksums (CRC-32/ISO-HDLC, ``zlib.crc32``'s)."""
READ_BLOCK = 1 << 22
"""Bytes read at a time."""


def buffers_checksum(buffers: Iterable[Any]) -> tuple[int, int]:
    """``(size, checksum)`` of the bytes of ``buffers`` written one after another."""
    crc, size = 0, 0
    for buffer in buffers:
        view = memoryview(buffer).cast("B")
        crc = crc32(view, crc)
        size += view.nbytes
    return size, crc


def file_checksum(path: str) -> tuple[int, int]:
    """``(size, checksum)`` of a file."""
    fd = os.open(path, os.O_RDONLY)
    try:
        size = os.fstat(fd).st_size
        return size, fd_checksum(fd, size)
    finally:
        os.close(fd)


def fd_checksum(fd: int, size: int) -> int:
    """Checksum of the first ``size`` bytes of an open file."""
    crc, offset = 0, 0
    while offset < size:
        block = os.pread(fd, min(READ_BLOCK, size - offset), offset)
        if not block:
            break
        crc = crc32(block, crc)
        offset += len(block)
    return crc
