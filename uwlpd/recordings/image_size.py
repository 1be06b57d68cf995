"""The size an encoded image declares in its header, read without decoding it.

Each parser reads a few fixed fields (PNG ``IHDR``, JPEG ``SOF``, TIFF's first IFD, the WebP
``VP8``/``VP8L``/``VP8X`` header, BMP's info header, QOI's header, the JPEG 2000 ``SIZ``
marker or JP2 ``ihdr`` box, AVIF's ``ispe`` properties, the JPEG XL ``SizeHeader``) and returns
``(width, height)`` in pixels, or ``None`` when the header is not there or not well formed.
Nothing here allocates more than the header it reads, so a decompression bomb is measured at the
cost of a few bytes.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterator

Size = tuple[int, int]
"""(width, height), px."""

_SOF = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}  # start-of-frame markers (not DHT, JPG, DAC)


def _png(data: bytes) -> Size | None:
    if len(data) < 24 or data[12:16] != b"IHDR":
        return None
    width, height = struct.unpack_from(">II", data, 16)
    return int(width), int(height)


def _jpeg(data: bytes) -> Size | None:
    pos = 2
    while pos + 4 <= len(data):
        if data[pos] != 0xFF:
            return None
        marker = data[pos + 1]
        if marker == 0xFF:  # fill byte
            pos += 1
            continue
        if marker == 0x01 or 0xD0 <= marker <= 0xD8:  # markers without a length
            pos += 2
            continue
        if marker in _SOF:
            if pos + 9 > len(data):
                return None
            height, width = struct.unpack_from(">HH", data, pos + 5)
            return int(width), int(height)
        if marker in (0xD9, 0xDA):  # end of image, or scan data before any frame header
            return None
        pos += 2 + int(struct.unpack_from(">H", data, pos + 2)[0])
    return None


def _tiff(data: bytes) -> Size | None:
    if len(data) < 16:
        return None
    order = "<" if data[:2] == b"II" else ">"
    big = struct.unpack_from(order + "H", data, 2)[0] == 43  # BigTIFF
    try:
        if big:
            offset = struct.unpack_from(order + "Q", data, 8)[0]
            count = struct.unpack_from(order + "Q", data, offset)[0]
            entry, first, value_at, wide = 20, offset + 8, 12, "Q"
        else:
            offset = struct.unpack_from(order + "I", data, 4)[0]
            count = struct.unpack_from(order + "H", data, offset)[0]
            entry, first, value_at, wide = 12, offset + 2, 8, "I"
        found: dict[int, int] = {}
        for i in range(min(int(count), 4096)):
            at = first + i * entry
            tag, kind = struct.unpack_from(order + "HH", data, at)
            if tag in (256, 257):  # ImageWidth, ImageLength
                code = {3: "H", 4: "I", 16: "Q"}.get(int(kind), wide)
                found[int(tag)] = int(struct.unpack_from(order + code, data, at + value_at)[0])
        return (found[256], found[257]) if len(found) == 2 else None
    except struct.error:
        return None


def _webp(data: bytes) -> Size | None:
    if len(data) < 30 or data[:4] != b"RIFF" or data[8:12] != b"WEBP":
        return None
    chunk = data[12:16]
    if chunk == b"VP8 " and data[23:26] == b"\x9d\x01\x2a":
        width, height = struct.unpack_from("<HH", data, 26)
        return int(width) & 0x3FFF, int(height) & 0x3FFF
    if chunk == b"VP8L" and data[20] == 0x2F:
        bits = int.from_bytes(data[21:25], "little")
        return (bits & 0x3FFF) + 1, ((bits >> 14) & 0x3FFF) + 1
    if chunk == b"VP8X":
        return int.from_bytes(data[24:27], "little") + 1, int.from_bytes(data[27:30], "little") + 1
    return None


def _bmp(data: bytes) -> Size | None:
    if len(data) < 26:
        return None
    header = struct.unpack_from("<I", data, 14)[0]
    if header == 12:  # BITMAPCOREHEADER
        width, height = struct.unpack_from("<HH", data, 18)
    else:
        width, height = struct.unpack_from("<ii", data, 18)
    return abs(int(width)), abs(int(height))


def _qoi(data: bytes) -> Size | None:
    if len(data) < 14:
        return None
    width, height = struct.unpack_from(">II", data, 4)
    return int(width), int(height)


def _boxes(data: bytes, start: int = 0, end: int | None = None) -> Iterator[tuple[bytes, int, int]]:
    """ISO base media / JP2 boxes: (type, payload start, payload end)."""
    end = len(data) if end is None else end
    pos = start
    while pos + 8 <= end:
        size, kind = struct.unpack_from(">I4s", data, pos)
        head = 8
        if size == 1 and pos + 16 <= end:
            size, head = struct.unpack_from(">Q", data, pos + 8)[0], 16
        elif size == 0:
            size = end - pos
        if size < head:
            return
        yield bytes(kind), pos + head, min(pos + int(size), end)
        pos += int(size)


def _j2k_codestream(data: bytes, at: int = 0) -> Size | None:
    if data[at:at + 4] != b"\xff\x4f\xff\x51" or len(data) < at + 24:
        return None
    xsiz, ysiz, xosiz, yosiz = struct.unpack_from(">IIII", data, at + 8)
    return int(xsiz) - int(xosiz), int(ysiz) - int(yosiz)


def _jpeg2000(data: bytes) -> Size | None:
    if data.startswith(b"\xff\x4f\xff\x51"):
        return _j2k_codestream(data)
    for kind, start, end in _boxes(data):
        if kind == b"jp2h":
            for inner, istart, _iend in _boxes(data, start, end):
                if inner == b"ihdr" and istart + 8 <= len(data):
                    height, width = struct.unpack_from(">II", data, istart)
                    return int(width), int(height)
        if kind == b"jp2c":
            return _j2k_codestream(data, start)
    return None


def _avif(data: bytes) -> Size | None:
    """The largest ``ispe`` (image spatial extents) property: the primary image or its grid."""
    meta = next(((start, end) for kind, start, end in _boxes(data) if kind == b"meta"), None)
    if meta is None:
        return None
    sizes = []
    at = data.find(b"ispe", *meta)
    while at >= 4 and at + 16 <= meta[1]:
        width, height = struct.unpack_from(">II", data, at + 8)  # after the full box's version and flags
        sizes.append((int(width), int(height)))
        at = data.find(b"ispe", at + 4, meta[1])
    return max(sizes, key=lambda s: s[0] * s[1]) if sizes else None


class _Bits:
    """Reads JPEG XL's bit stream: least significant bit first."""

    def __init__(self, data: bytes, start: int) -> None:
        self.data, self.pos = data, start * 8

    def read(self, count: int) -> int:
        value = 0
        for i in range(count):
            byte = self.data[self.pos >> 3]
            value |= ((byte >> (self.pos & 7)) & 1) << i
            self.pos += 1
        return value

    def u32(self) -> int:
        """The ``U32(Bits(9) + 1, Bits(13) + 1, Bits(18) + 1, Bits(30) + 1)`` of a size."""
        return self.read((9, 13, 18, 30)[self.read(2)]) + 1


_JXL_RATIOS = {1: (1, 1), 2: (12, 10), 3: (4, 3), 4: (3, 2), 5: (16, 9), 6: (5, 4), 7: (2, 1)}


def _jxl_codestream(data: bytes, at: int) -> Size | None:
    if data[at:at + 2] != b"\xff\x0a":
        return None
    try:
        bits = _Bits(data, at + 2)
        small = bits.read(1)
        height = (bits.read(5) + 1) * 8 if small else bits.u32()
        ratio = bits.read(3)
        if ratio:
            num, den = _JXL_RATIOS[ratio]
            return height * num // den, height
        width = (bits.read(5) + 1) * 8 if small else bits.u32()
        return width, height
    except IndexError:
        return None


def _jpegxl(data: bytes) -> Size | None:
    if data.startswith(b"\xff\x0a"):
        return _jxl_codestream(data, 0)
    for kind, start, _end in _boxes(data):
        if kind == b"jxlc":
            return _jxl_codestream(data, start)
        if kind == b"jxlp":  # a partial codestream: a 4-byte index first
            return _jxl_codestream(data, start + 4)
    return None


PARSERS: dict[str, Callable[[bytes], Size | None]] = {
    "png": _png, "jpeg": _jpeg, "tiff": _tiff, "webp": _webp, "bmp": _bmp, "qoi": _qoi,
    "jpeg2000": _jpeg2000, "avif": _avif, "jpegxl": _jpegxl,
}
"""Header parser by codec (the names of :mod:`uwlpd.recordings.compressed`)."""


def declared_size(data: bytes, codec: str) -> Size | None:
    """The ``(width, height)`` an encoded image of ``codec`` declares, or ``None`` if unreadable.

    >>> import struct
    >>> declared_size(b"\\x89PNG\\r\\n\\x1a\\n" + struct.pack(">I4sII", 13, b"IHDR", 12000, 9000), "png")
    (12000, 9000)
    >>> declared_size(b"qoif", "qoi") is None
    True
    """
    parser = PARSERS.get(codec)
    if parser is None:
        return None
    try:
        return parser(data)
    except (struct.error, IndexError):
        return None
