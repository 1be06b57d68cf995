"""MCAP checksums: chunk CRCs, the data-section CRC, chunk sizes; what a bag cannot tell."""

from __future__ import annotations

import re
import struct
from pathlib import Path

import numpy as np
import pytest

from tests.recordings import default_streams, msgdef, write_bag
from uwlpd.errors import CorruptRecordingError
from uwlpd.recordings import open_recording
from uwlpd.recordings.mcap import MAX_CHUNK_BYTES


def _write(path: Path, *, compression: str = "none", data_crcs: bool = False, chunk_crcs: bool = True) -> Path:
    """The default streams (2 frames each) in an MCAP with these writer options."""
    import io

    from mcap.writer import CompressionType
    from mcap.writer import Writer as McapWriter
    from mcap_ros2.writer import Writer

    kind = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}[compression]
    with open(path, "wb") as fh:
        writer = Writer(io.BytesIO())  # the ROS 2 serializer, over an mcap Writer with the options asked for
        writer._writer = McapWriter(fh, compression=kind, enable_crcs=chunk_crcs, enable_data_crcs=data_crcs)
        writer._writer.start(profile="ros2", library="uwlpd tests")
        schemas: dict[str, object] = {}
        for log_time, (topic, msgtype, fields) in enumerate(default_streams()):
            if msgtype not in schemas:
                schemas[msgtype] = writer.register_msgdef(msgtype, msgdef(msgtype))
            writer.write_message(topic, schemas[msgtype], fields, log_time=log_time, publish_time=log_time)
        writer.finish()
    return path


def _top_level(data: bytes) -> list[tuple[int, int]]:
    """(opcode, offset) of each record of the data section, after the 8-byte magic."""
    out, pos = [], 8
    while pos + 9 <= len(data) and data[pos] != 0x0F:  # to DATA_END
        out.append((data[pos], pos))
        pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
    return out


def _flip_pixel(path: Path) -> None:
    """Flip one bit of the first color frame's first pixel (found by its bytes in the file)."""
    data = bytearray(path.read_bytes())
    at = data.find(bytes(range(18)))  # color frame 0 is 0..17 (tests.recordings.color_frames)
    assert at > 0
    data[at] ^= 0x01
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("compression", ["none", "zstd", "lz4"])
def test_every_compression_reads_the_same_frames(tmp_path: Path, compression: str) -> None:
    rec = open_recording(_write(tmp_path / "x.mcap", compression=compression))
    np.testing.assert_array_equal(rec.color.frames[0].ravel(), np.arange(18, dtype=np.uint8))


def test_a_flipped_pixel_is_a_chunk_crc_error(tmp_path: Path) -> None:
    path = _write(tmp_path / "x.mcap")
    _flip_pixel(path)
    message = (rf"^{re.escape(str(path))}: record \d+ \(an uncompressed chunk\): CRC-32 mismatch, the chunk's "
               r"bytes are damaged; re-copy the recording$")  # as docs/recordings.md shows it
    with pytest.raises(CorruptRecordingError, match=message):
        open_recording(path)


def test_without_chunk_crcs_a_flipped_pixel_reads_as_data(tmp_path: Path) -> None:
    """A writer may leave the CRCs out (0): nothing to check, the pixel changes (documented)."""
    path = _write(tmp_path / "x.mcap", chunk_crcs=False)
    _flip_pixel(path)
    assert open_recording(path).color.frames[0, 0, 0, 0] == 1


def test_the_data_section_crc_is_checked_where_stored(tmp_path: Path) -> None:
    """A flip in a message index record (outside every chunk) is caught by the data-section CRC."""
    path = _write(tmp_path / "x.mcap", data_crcs=True)
    assert open_recording(path).color.frames.shape == (2, 2, 3, 3)
    data = bytearray(path.read_bytes())
    at = next(pos for opcode, pos in _top_level(bytes(data)) if opcode == 0x07)  # MESSAGE_INDEX
    data[at + 9] ^= 0x40  # its channel id: unused by the reader, covered by the CRC
    path.write_bytes(bytes(data))
    with pytest.raises(CorruptRecordingError, match=rf"^{path}: not a readable MCAP file .*checksum mismatch"):
        open_recording(path)


def test_a_chunk_declaring_more_than_the_limit_is_refused(tmp_path: Path) -> None:
    path = _write(tmp_path / "x.mcap")
    data = bytearray(path.read_bytes())
    chunk = next(pos for opcode, pos in _top_level(bytes(data)) if opcode == 0x06)  # CHUNK
    struct.pack_into("<Q", data, chunk + 9 + 16, MAX_CHUNK_BYTES + 1)  # its uncompressed_size
    path.write_bytes(bytes(data))
    with pytest.raises(CorruptRecordingError, match=r"declares 1,073,741,825 bytes uncompressed; the limit is"):
        open_recording(path)


def test_a_bag_has_no_checksum_a_flipped_pixel_reads_as_data(tmp_path: Path) -> None:
    path = write_bag(tmp_path / "x.bag", default_streams())
    _flip_pixel(path)
    assert open_recording(path).stream("color").frames[0, 0, 0, 0] == 1


def test_a_truncated_bag_is_an_error(tmp_path: Path) -> None:
    path = write_bag(tmp_path / "x.bag", default_streams())
    path.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(CorruptRecordingError, match=rf"^{path}: not a readable ROS 1 bag"):
        open_recording(path)

