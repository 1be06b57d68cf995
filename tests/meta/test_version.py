"""Format version rules: any minor of our major opens; other majors are refused clearly."""

from __future__ import annotations

import pytest

from uwlpd.errors import FormatVersionError
from uwlpd.meta.version import FORMAT_VERSION, check_format_version, is_newer_minor


def test_current_version() -> None:
    assert FORMAT_VERSION == "1.4"
    assert check_format_version("1.4", "ds") == (1, 4)
    assert check_format_version("1.3", "ds") == (1, 3)
    assert check_format_version("1.2", "ds") == (1, 2)
    assert check_format_version("1.1", "ds") == (1, 1)
    assert check_format_version("1.0", "ds") == (1, 0)  # datasets written before 1.1 still open


@pytest.mark.parametrize(
    ("stored", "reader", "ok"),
    [
        ("1.0", (1, 3), True),   # older minor
        ("1.7", (1, 3), True),   # newer minor
        ("1.3", (1, 3), True),
        ("0.9", (1, 3), False),  # older major
        ("2.0", (1, 3), False),  # newer major
    ],
)
def test_older_newer_major_minor(stored: str, reader: tuple[int, int], ok: bool) -> None:
    if ok:
        assert check_format_version(stored, "ds.zarr", reader=reader) == tuple(map(int, stored.split(".")))
    else:
        with pytest.raises(FormatVersionError, match=r"ds\.zarr uses uwlpd format .* reads format"):
            check_format_version(stored, "ds.zarr", reader=reader)


def test_newer_major_says_what_to_do() -> None:
    with pytest.raises(FormatVersionError, match="pip install --upgrade uwlpd"):
        check_format_version("2.1", "x")


@pytest.mark.parametrize("bad", ["1", "1.0.0", "v1.0", 1.0, None, ""])
def test_malformed(bad: object) -> None:
    with pytest.raises(FormatVersionError, match=r"major\.minor"):
        check_format_version(bad, "x")


def test_is_newer_minor() -> None:
    assert is_newer_minor((1, 5)) and not is_newer_minor((1, 4)) and not is_newer_minor((1, 0))
    assert not is_newer_minor((2, 2))
