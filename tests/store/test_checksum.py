"""Commit-record checksums are zlib's CRC-32, however the bytes arrive (buffers, files, blocks)."""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np
import pytest

from uwlpd.store import checksum


@pytest.mark.parametrize("sizes", [[0], [1], [7, 0, 4093], [1 << 16, 3, 1 << 20]])
def test_buffers_checksum_is_zlibs_crc32_of_the_bytes_written_in_turn(sizes: list[int]) -> None:
    rng = np.random.default_rng(sum(sizes))
    buffers = [rng.integers(0, 256, n, dtype=np.uint8) for n in sizes]
    joined = b"".join(b.tobytes() for b in buffers)
    assert checksum.buffers_checksum(buffers) == (len(joined), zlib.crc32(joined))
    # a multi-byte array counts its bytes, as written
    words = rng.integers(0, 1 << 16, (3, 5), dtype=np.uint16)
    assert checksum.buffers_checksum([words]) == (words.nbytes, zlib.crc32(words.tobytes()))


def test_file_checksum_reads_in_blocks_and_agrees(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    data = np.random.default_rng(1).integers(0, 256, 10_007, dtype=np.uint8).tobytes()
    path = tmp_path / "f"
    path.write_bytes(data)
    monkeypatch.setattr(checksum, "READ_BLOCK", 1000)  # eleven blocks, the last one short
    assert checksum.file_checksum(str(path)) == (len(data), zlib.crc32(data))
    path.write_bytes(b"")
    assert checksum.file_checksum(str(path)) == (0, 0)
