"""The release manifest (``manifest.json``): what a release holds and how to check it.

A manifest lists every file of the release with its sha256 and size, a content digest per
trial and calibration (independent of how the data is encoded), the versions involved, the
parent release and the splits. It is the last file written to a release, so its presence
marks the release complete.
"""

from __future__ import annotations

import hashlib
import json
import re
from typing import Any, Literal

from pydantic import Field, ValidationError, field_validator

from uwlpd.errors import ManifestError
from uwlpd.meta.base import StrictModel, check_id
from uwlpd.meta.dataset import SEMVER_PATTERN
from uwlpd.release.paths import relpath_problem

MANIFEST_NAME = "manifest.json"
SIGNATURE_NAME = "manifest.json.sig"
"""Detached ed25519 signature over the bytes of ``manifest.json`` (``uwlpd release sign``)."""
CARD_NAME = "README.md"
CROISSANT_NAME = "croissant.json"
TRIALS_TABLE_NAME = "trials.csv"
TRIALS_PARQUET_NAME = "trials.parquet"
"""The catalog as Parquet, typed as :meth:`Catalog.to_arrow <uwlpd.store.Catalog.to_arrow>` (``trials.csv`` as text)."""
FRAMES_TABLE_NAME = "frames.parquet"
"""The frame table of a release: one row per frame (trial_id, frame and the frame fields)."""
SPLITS_TABLE_NAME = "splits.parquet"
"""The trials of each split: one row per (split, trial_id), splits by name, trials in catalog order."""
SITE_NAME = "site"
"""The dataset browser's folder in a release (``release build --site``); its entry page is ``site/index.html``."""
STORE_NAMES = {"zarr": "dataset.zarr", "hdf5": "dataset.h5"}
"""Path of the dataset store inside a release, by store format."""

MANIFEST_VERSION = 1
"""Version of the manifest schema itself (not the dataset's format or content version)."""

_SHA256 = r"^[0-9a-f]{64}$"


class FileEntry(StrictModel):
    """One file of the release."""

    sha256: str = Field(pattern=_SHA256)
    size: int = Field(ge=0, description="Size in bytes.")


class RecordDigest(StrictModel):
    """Content digest of one trial or calibration, independent of encoding.

    ``arrays`` holds one digest per array over its dtype, shape, attributes and decoded bytes;
    ``attrs`` the digest of the group's attributes as canonical JSON; ``digest`` combines them.
    """

    digest: str = Field(pattern=_SHA256)
    attrs: str = Field(pattern=_SHA256)
    arrays: dict[str, str] = Field(default_factory=dict)


class Split(StrictModel):
    """A named subset of trials: a query over the catalog (``docs/query.md``)."""

    query: str = Field(min_length=1)
    trials: int = Field(0, ge=0, description="Trials the query selects in this release.")


class ParentRelease(StrictModel):
    """The release this one follows."""

    version: str = Field(pattern=SEMVER_PATTERN)
    manifest_sha256: str = Field(pattern=_SHA256, description="sha256 of the parent's manifest.json.")


class ReleaseManifest(StrictModel):
    """Everything ``manifest.json`` records about a release."""

    manifest_version: int = MANIFEST_VERSION
    name: str
    version: str = Field(pattern=SEMVER_PATTERN, description="Content version of the release.")
    format_version: str = Field(description="uwlpd_format of the dataset store.")
    uwlpd_version: str = Field(description="Version of uwlpd that built the release.")
    created: str = Field(description="ISO 8601 UTC time the release was built.")
    store: str = Field(description="Path of the dataset store inside the release (relative, '/').")
    store_format: Literal["zarr", "hdf5"] = Field(description="'zarr' or 'hdf5'.")
    parent: ParentRelease | None = None
    splits: dict[str, Split] = Field(default_factory=dict)
    trials: dict[str, RecordDigest] = Field(default_factory=dict)
    calibrations: dict[str, RecordDigest] = Field(default_factory=dict)
    files: dict[str, FileEntry] = Field(default_factory=dict, description="Every file but the manifest.")

    @field_validator("store")
    @classmethod
    def _store_inside(cls, value: str) -> str:
        problem = relpath_problem(value)
        if problem is not None:
            raise ValueError(f"{value!r} must be a relative path inside the release ({problem})")
        return value

    @field_validator("files")
    @classmethod
    def _files_inside(cls, value: dict[str, FileEntry]) -> dict[str, FileEntry]:
        for relpath in value:
            problem = relpath_problem(relpath)
            if problem is not None:
                raise ValueError(f"file {relpath!r} must be a relative path inside the release ({problem})")
            if relpath in (MANIFEST_NAME, SIGNATURE_NAME):
                raise ValueError(f"{relpath} cannot list itself")
        return value

    @field_validator("trials", "calibrations")
    @classmethod
    def _ids(cls, value: dict[str, RecordDigest]) -> dict[str, RecordDigest]:
        for rid in value:
            check_id(rid, "id")
        return value


def canonical_json(value: Any) -> bytes:
    """``value`` as canonical JSON bytes: sorted keys, no spaces, UTF-8, no NaN."""
    try:
        text = json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    except ValueError as exc:
        raise ManifestError(f"value cannot be written as canonical JSON: {exc}") from None
    return text.encode()


def manifest_bytes(manifest: ReleaseManifest) -> bytes:
    """The bytes of ``manifest.json`` (indented, sorted keys, trailing newline)."""
    return (json.dumps(manifest.model_dump(mode="json"), indent=1, sort_keys=True) + "\n").encode()


def parse_manifest(data: bytes, where: str) -> ReleaseManifest:
    """Parse and validate the bytes of a ``manifest.json``.

    Args:
        data: the file's bytes.
        where: the file's path or URL, for messages.

    Raises:
        ManifestError: not JSON, or not a valid manifest (the message names the field).
    """
    try:
        raw = json.loads(data)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:  # JSONDecodeError is a ValueError
        raise ManifestError(f"{where} is not valid JSON: {exc}") from None
    if not isinstance(raw, dict):
        raise ManifestError(f"{where} is not a valid release manifest: a JSON object is expected, "
                            f"not {type(raw).__name__}")
    _check_manifest_version(raw.get("manifest_version", MANIFEST_VERSION), where)
    try:
        manifest = ReleaseManifest.model_validate(raw)
    except ValidationError as exc:
        problems = "; ".join(f"{'.'.join(map(str, e['loc'])) or '(top)'}: {e['msg'].removeprefix('Value error, ')}"
                             for e in exc.errors()[:10])
        raise ManifestError(f"{where} is not a valid release manifest: {problems}") from None
    if store_files(manifest.store, manifest.store_format) & set(manifest.files) == set():
        raise ManifestError(f"{where} is not a valid release manifest: store: {manifest.store!r} is not among "
                            "its files")
    return manifest


def _check_manifest_version(value: Any, where: str) -> None:
    if not isinstance(value, int) or isinstance(value, bool):
        raise ManifestError(f"{where} is not a valid release manifest: manifest_version: an integer is "
                            f"expected, not {json.dumps(value)[:40]}")
    if value > MANIFEST_VERSION:
        raise ManifestError(
            f"{where} has manifest_version {value}, newer than this uwlpd reads "
            f"({MANIFEST_VERSION}): pip install --upgrade uwlpd"
        )
    if value < 1:
        raise ManifestError(f"{where} is not a valid release manifest: manifest_version: {value} is not a "
                            f"manifest version (this uwlpd reads 1 to {MANIFEST_VERSION})")


def store_files(store: str, store_format: str) -> set[str]:
    """The file that marks the store among a manifest's files: ``<store>/zarr.json`` or the HDF5 file."""
    return {f"{store}/zarr.json"} if store_format == "zarr" else {store}


def manifest_digest(data: bytes) -> str:
    """sha256 of a manifest's bytes, as recorded by a child release."""
    return hashlib.sha256(data).hexdigest()


_SEMVER = re.compile(SEMVER_PATTERN)


def semver_key(version: str) -> tuple[int, int, int, int, tuple[tuple[int, int | str], ...]]:
    """A sort key implementing semver precedence (a pre-release sorts before its release).

    >>> semver_key("1.2.0") > semver_key("1.2.0-rc.1") > semver_key("1.1.9")
    True
    """
    match = _SEMVER.fullmatch(version)
    if match is None:
        raise ManifestError(f"{version!r} is not a semver version (MAJOR.MINOR.PATCH, e.g. 1.2.0)")
    major, minor, patch = (int(match.group(i)) for i in (1, 2, 3))
    pre = match.group(4)
    if not pre:
        return major, minor, patch, 1, ()
    parts = tuple((0, int(p)) if p.isdigit() else (1, p) for p in pre[1:].split("."))
    return major, minor, patch, 0, parts
