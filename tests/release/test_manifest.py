"""Reading ``manifest.json``: every malformed field is a ``ManifestError`` naming it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from uwlpd.cli.main import cli
from uwlpd.errors import ManifestError
from uwlpd.release import read_manifest
from uwlpd.release.manifest import MANIFEST_NAME, parse_manifest


def _good(release: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((release / MANIFEST_NAME).read_text())
    return data


def _broken(release: Path, key: str, value: Any) -> bytes:
    data = _good(release)
    if value is _DELETE:
        del data[key]
    else:
        data[key] = value
    return json.dumps(data).encode()


_DELETE = object()

CASES = [
    ("manifest_version", "2", r"manifest_version: an integer is expected, not \"2\""),
    ("manifest_version", True, "manifest_version: an integer is expected, not true"),
    ("manifest_version", None, "manifest_version: an integer is expected, not null"),
    ("manifest_version", 0, r"manifest_version: 0 is not a manifest version \(this uwlpd reads 1 to 1\)"),
    ("manifest_version", 2, r"manifest_version 2, newer than this uwlpd reads \(1\): pip install --upgrade"),
    ("name", _DELETE, "name: Field required"),
    ("name", 7, "name: Input should be a valid string"),
    ("version", "1.0", "version: String should match pattern"),
    ("store", "../../other.zarr", r"store: '\.\./\.\./other\.zarr' must be a relative path inside the release"),
    ("store", "elsewhere.zarr", r"store: 'elsewhere\.zarr' is not among its files"),
    ("store", ["dataset.zarr"], "store: Input should be a valid string"),
    ("store_format", "tar", "store_format: Input should be 'zarr' or 'hdf5'"),
    ("files", [], "files: Input should be a valid dictionary"),
    ("files", {"README.md": {"sha256": "x", "size": 1}}, r"files\.README\.md\.sha256: String should match"),
    ("files", {"README.md": {"sha256": "0" * 64, "size": "1"}}, r"files\.README\.md\.size: Input should be"),
    ("trials", {"r0": "digest"}, r"trials\.r0: Input should be a valid dictionary"),
    ("trials", {"../r0": {"digest": "0" * 64, "attrs": "0" * 64}}, r"trials: .*id '\.\./r0' is invalid"),
    ("splits", {"test": {"query": ""}}, r"splits\.test\.query: String should have at least 1 character"),
    ("parent", {"version": "1.0.0"}, r"parent\.manifest_sha256: Field required"),
    ("surprise", 1, "surprise: Extra inputs are not permitted"),
]


@pytest.mark.parametrize(("key", "value", "message"), CASES, ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_malformed_field_is_named(release: Path, key: str, value: Any, message: str) -> None:
    with pytest.raises(ManifestError, match=message):
        parse_manifest(_broken(release, key, value), "REL/manifest.json")


@pytest.mark.parametrize(("data", "message"), [
    (b"[1, 2]", "a JSON object is expected, not list"),
    (b"{\"name\": ", "is not valid JSON"),
    (b"\xff\xfe", "is not valid JSON"),
    (b"[" * 100_000 + b"]" * 100_000, "is not valid JSON"),
    (b"{\"manifest_version\": " + b"9" * 5000 + b"}", "is not valid JSON"),
])
def test_not_a_manifest(data: bytes, message: str) -> None:
    with pytest.raises(ManifestError, match=message):
        parse_manifest(data, "REL/manifest.json")


def test_good_manifest_reads(release: Path) -> None:
    assert parse_manifest((release / MANIFEST_NAME).read_bytes(), "x") == read_manifest(release)


@pytest.mark.parametrize("command", ["verify", "diff", "publish"])
def test_cli_reports_a_bad_field_without_traceback(tmp_path: Path, release: Path, command: str) -> None:
    (release / MANIFEST_NAME).write_bytes(_broken(release, "manifest_version", "2"))
    args = {"verify": [str(release)], "diff": [str(release), str(release)],
            "publish": [str(release), str(tmp_path / "pub")]}[command]
    result = CliRunner().invoke(cli, ["release", command, *args])
    assert result.exit_code == 1
    assert result.stderr.startswith("error: ") and "manifest_version: an integer is expected" in result.stderr
    assert "Traceback" not in result.stderr and isinstance(result.exception, SystemExit)
