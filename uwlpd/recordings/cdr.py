"""Direct parsers of the fixed layouts of image messages, in ROS 2 CDR and ROS 1 serialization.

The generic ROS 2 decoder costs ~3 ms per 640x480 Image; these read the few header fields and
return the pixel payload as a zero-copy ``memoryview`` slice of the message bytes.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any

from uwlpd.errors import CorruptRecordingError


@dataclass(frozen=True)
class ImageHeader:
    """The fields of ``sensor_msgs/Image`` (or ``CompressedImage``: ``encoding`` = format)."""

    stamp_ns: int
    height: int
    width: int
    encoding: str
    bigendian: bool
    step: int
    data: memoryview


class _Cursor:
    """Reads CDR primitives with alignment relative to the end of the encapsulation header."""

    def __init__(self, buf: memoryview, where: str) -> None:
        if len(buf) < 4:
            raise CorruptRecordingError(f"{where}: message of {len(buf)} bytes is too short")
        kind = bytes(buf[:2])
        if kind not in (b"\x00\x00", b"\x00\x01"):
            raise CorruptRecordingError(f"{where}: unknown CDR encapsulation {kind.hex()}")
        self.order = "<" if kind == b"\x00\x01" else ">"
        self.buf, self.pos, self.where = buf, 4, where

    def _align(self, size: int) -> None:
        self.pos += (-(self.pos - 4)) % size

    def u32(self) -> int:
        self._align(4)
        return int(self._unpack("I", 4))

    def i32(self) -> int:
        self._align(4)
        return int(self._unpack("i", 4))

    def u8(self) -> int:
        return int(self._unpack("B", 1))

    def _unpack(self, code: str, size: int) -> Any:
        if self.pos + size > len(self.buf):
            raise CorruptRecordingError(f"{self.where}: message ends inside its header (truncated)")
        value = struct.unpack_from(self.order + code, self.buf, self.pos)[0]
        self.pos += size
        return value

    def string(self) -> str:
        length = self.u32()
        raw = self.take(length)
        return bytes(raw).rstrip(b"\x00").decode("utf-8", errors="replace")

    def take(self, length: int) -> memoryview:
        if self.pos + length > len(self.buf):
            raise CorruptRecordingError(
                f"{self.where}: message declares {length} bytes but only {len(self.buf) - self.pos} remain (truncated)"
            )
        out = self.buf[self.pos:self.pos + length]
        self.pos += length
        return out


class _Ros1Cursor:
    """Reads ROS 1 serialization: little endian, no alignment, strings without NUL."""

    def __init__(self, buf: memoryview, where: str) -> None:
        self.buf, self.pos, self.where = buf, 0, where

    def u32(self) -> int:
        if self.pos + 4 > len(self.buf):
            raise CorruptRecordingError(f"{self.where}: message ends inside its header (truncated)")
        value = int(struct.unpack_from("<I", self.buf, self.pos)[0])
        self.pos += 4
        return value

    def u8(self) -> int:
        if self.pos >= len(self.buf):
            raise CorruptRecordingError(f"{self.where}: message ends inside its header (truncated)")
        self.pos += 1
        return int(self.buf[self.pos - 1])

    def take(self, length: int) -> memoryview:
        if self.pos + length > len(self.buf):
            raise CorruptRecordingError(f"{self.where}: message declares {length} bytes, fewer remain (truncated)")
        out = self.buf[self.pos:self.pos + length]
        self.pos += length
        return out

    def string(self) -> str:
        return bytes(self.take(self.u32())).decode("utf-8", errors="replace")


def _image(cur: _Cursor | _Ros1Cursor, stamp_ns: int) -> ImageHeader:
    """The fields of an Image after its stamp (frame_id, size, encoding, layout, payload)."""
    cur.string()  # frame_id
    height, width = cur.u32(), cur.u32()
    encoding = cur.string()
    bigendian = bool(cur.u8())
    step = cur.u32()
    payload = cur.take(cur.u32())
    return ImageHeader(stamp_ns, height, width, encoding, bigendian, step, payload)


def _compressed(cur: _Cursor | _Ros1Cursor, stamp_ns: int) -> ImageHeader:
    """The fields of a CompressedImage after its stamp (frame_id, format, payload)."""
    cur.string()
    fmt = cur.string()
    payload = cur.take(cur.u32())
    return ImageHeader(stamp_ns, 0, 0, fmt, False, 0, payload)


def _ros2_stamp(cur: _Cursor) -> int:
    sec, nsec = cur.i32(), cur.u32()
    return sec * 1_000_000_000 + nsec


def parse_ros2_image(data: bytes | memoryview, where: str) -> ImageHeader:
    """Parse a CDR-encoded ``sensor_msgs/msg/Image``."""
    cur = _Cursor(memoryview(data), where)
    return _image(cur, _ros2_stamp(cur))


def parse_ros2_compressed(data: bytes | memoryview, where: str) -> ImageHeader:
    """Parse a CDR-encoded ``sensor_msgs/msg/CompressedImage`` (``encoding`` = its format)."""
    cur = _Cursor(memoryview(data), where)
    return _compressed(cur, _ros2_stamp(cur))


def _ros1_stamp(cur: _Ros1Cursor) -> int:
    cur.u32()  # seq
    sec, nsec = cur.u32(), cur.u32()
    return sec * 1_000_000_000 + nsec


def parse_ros1_image(data: bytes | memoryview, where: str) -> ImageHeader:
    """Parse a ROS 1 serialized ``sensor_msgs/Image``."""
    cur = _Ros1Cursor(memoryview(data), where)
    return _image(cur, _ros1_stamp(cur))


def parse_ros1_compressed(data: bytes | memoryview, where: str) -> ImageHeader:
    """Parse a ROS 1 serialized ``sensor_msgs/CompressedImage``."""
    cur = _Ros1Cursor(memoryview(data), where)
    return _compressed(cur, _ros1_stamp(cur))
