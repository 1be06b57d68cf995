"""The on-disk format version and the check every reader runs on open."""

from __future__ import annotations

import re

from uwlpd.errors import FormatVersionError

FORMAT_VERSION = "1.4"
"""Format version this uwlpd writes (``uwlpd_format`` root attribute, ``major.minor``)."""

FORMAT_MAJOR, FORMAT_MINOR = (int(p) for p in FORMAT_VERSION.split("."))

_VERSION_RE = re.compile(r"^(\d+)\.(\d+)$")


def parse_format_version(value: object, where: str) -> tuple[int, int]:
    """Parse a ``major.minor`` format version, raising :class:`FormatVersionError` if malformed."""
    match = _VERSION_RE.fullmatch(value) if isinstance(value, str) else None
    if match is None:
        raise FormatVersionError(
            f"{where}: uwlpd_format is {value!r}, expected a 'major.minor' string such as "
            f"{FORMAT_VERSION!r}"
        )
    return int(match.group(1)), int(match.group(2))


def check_format_version(
    value: object, where: str, reader: tuple[int, int] = (FORMAT_MAJOR, FORMAT_MINOR)
) -> tuple[int, int]:
    """Check that this uwlpd can read a dataset of format ``value``.

    Any minor version of our major is readable (newer minors only add optional content, which
    is ignored); an older or newer major is refused with an error that says what to do.

    Args:
        value: the ``uwlpd_format`` attribute as stored.
        where: the dataset path or URL, for the message.
        reader: the format version of this reader (a parameter for tests).

    Returns:
        ``(major, minor)`` of the dataset.
    """
    major, minor = parse_format_version(value, where)
    reader_major = reader[0]
    if major > reader_major:
        raise FormatVersionError(
            f"{where} uses uwlpd format {major}.{minor}, newer than this uwlpd reads "
            f"(format {reader_major}.x); a uwlpd that reads format {major}.x is needed: "
            "pip install --upgrade uwlpd"
        )
    if major < reader_major:
        raise FormatVersionError(
            f"{where} uses uwlpd format {major}.{minor}, older than this uwlpd reads "
            f"(format {reader_major}.x); a uwlpd release that reads format {major}.x is needed"
        )
    return major, minor


def is_newer_minor(version: tuple[int, int]) -> bool:
    """Whether a readable dataset was written by a newer minor format (extra fields ignored)."""
    return version[0] == FORMAT_MAJOR and version[1] > FORMAT_MINOR
