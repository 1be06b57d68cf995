"""The color codec of a dataset: a small parsed spec (``--color-codec``).

``lossless`` (blosc lz4, the default), ``jpeg[:QUALITY]`` (one JPEG per frame), ``jpegxl[:lossless|QUALITY]``
(one JPEG XL per frame) and ``video[:CRF]`` (the benchmark's point of comparison, see docs/format.md). Depth,
thermal and labels are always stored losslessly; only the color array takes this codec.

>>> parse_color_codec("jpeg")
ColorCodec(kind='jpeg', quality=95)
>>> str(parse_color_codec("jpegxl:lossless"))
'jpegxl:lossless'
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from uwlpd.errors import ColorCodecError

ColorKind = Literal["lossless", "jpeg", "jpegxl", "video"]

DEFAULT_QUALITY: dict[str, int] = {"jpeg": 95, "jpegxl": 90, "video": 30}
"""Quality (JPEG, JPEG XL: 1-100) or CRF (video: 0-63) when the spec gives none."""
LOSSLESS_QUALITY = 100
"""``jpegxl:lossless`` is stored as quality 100 (JPEG XL's mathematically lossless mode)."""
_RANGES: dict[str, tuple[int, int]] = {"jpeg": (1, 100), "jpegxl": (1, 100), "video": (0, 63)}
SPEC_HELP = "lossless | jpeg[:1-100] | jpegxl[:lossless|1-100] | video[:CRF 0-63]"


@dataclass(frozen=True)
class ColorCodec:
    """How a dataset stores color.

    Attributes:
        kind: ``lossless``, ``jpeg``, ``jpegxl`` or ``video``.
        quality: JPEG/JPEG XL quality 1-100 (JPEG XL 100: lossless), video CRF; ``None`` for lossless.
    """

    kind: ColorKind
    quality: int | None = None

    @property
    def lossy(self) -> bool:
        """Whether decoded frames may differ from the frames written."""
        return self.kind != "lossless" and not (self.kind == "jpegxl" and self.quality == LOSSLESS_QUALITY)

    def __str__(self) -> str:
        if self.kind == "lossless":
            return "lossless"
        if self.kind == "jpegxl" and self.quality == LOSSLESS_QUALITY:
            return "jpegxl:lossless"
        return f"{self.kind}:{self.quality}"


LOSSLESS = ColorCodec("lossless")


def parse_color_codec(text: str | ColorCodec | None) -> ColorCodec:
    """Parse ``kind[:setting]`` (case-insensitive, surrounding space ignored); ``None`` is lossless.

    Raises:
        ColorCodecError: an unknown kind, a setting that is not a number in range.
    """
    if text is None:
        return LOSSLESS
    if isinstance(text, ColorCodec):
        return text
    kind, _, setting = text.strip().lower().partition(":")
    if kind == "lossless" and not setting:
        return LOSSLESS
    if kind not in _RANGES:
        raise ColorCodecError(f"color codec {text!r}: unknown kind {kind!r}; expected {SPEC_HELP}")
    if kind == "jpegxl" and setting == "lossless":
        return ColorCodec("jpegxl", LOSSLESS_QUALITY)
    if not setting:
        return ColorCodec(kind, DEFAULT_QUALITY[kind])  # type: ignore[arg-type]
    lo, hi = _RANGES[kind]
    try:
        value = int(setting)
    except ValueError:
        raise ColorCodecError(
            f"color codec {text!r}: {setting!r} is not a whole number; expected {SPEC_HELP}") from None
    if not lo <= value <= hi:
        what = "CRF" if kind == "video" else "quality"
        raise ColorCodecError(f"color codec {text!r}: {what} {value} is outside {lo}-{hi}")
    return ColorCodec(kind, value)  # type: ignore[arg-type]
