"""Checking a release against its manifest: its signature (optional), every file's size and
sha256, nothing missing, extra or linked, and every trial's content digest recomputed."""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from typing import Any

from uwlpd.errors import IncompleteReleaseError, ReleaseVerifyError, UwlpdError
from uwlpd.progress import Progress
from uwlpd.release.digest import dataset_digests
from uwlpd.release.hashing import FileTree, default_workers, hash_files, storage_errors
from uwlpd.release.manifest import (
    MANIFEST_NAME,
    SIGNATURE_NAME,
    FileEntry,
    RecordDigest,
    ReleaseManifest,
    parse_manifest,
)
from uwlpd.release.paths import check_regular_file
from uwlpd.release.reading import read_manifest_bytes, release_tree, store_url
from uwlpd.release.signing import check_signature, key_id, load_public_key
from uwlpd.store.dataset import open_dataset

logger = logging.getLogger(__name__)


@dataclass
class VerifyReport:
    """What :func:`verify_release` found.

    Attributes:
        release: the release's path or URL.
        incomplete: the release has no ``manifest.json`` (nothing else was checked).
        version: the release's content version (``None`` when incomplete).
        checked: files whose size and sha256 were checked.
        missing: files in the manifest but not in the release.
        extra: files in the release but not in the manifest.
        changed: file -> what differs (size or sha256, or why it could not be read).
        unsafe: entry -> why a release may not hold it (a symbolic link, a special file, an
            unsafe name); it is never followed or read.
        digests_checked: trials and calibrations whose content digests were recomputed.
        records: ``"trial ID"`` or ``"calibration ID"`` -> how it differs from the manifest's digest.
        digests_skipped: why the digests were not recomputed (``None`` when they were).
        signature_key: id of the public key whose valid signature was checked, else ``None``.
        signature_error: why the signature does not hold (then nothing else is checked), else ``None``.
    """

    release: str
    incomplete: bool = False
    version: str | None = None
    checked: int = 0
    missing: list[str] = field(default_factory=list)
    extra: list[str] = field(default_factory=list)
    changed: dict[str, str] = field(default_factory=dict)
    unsafe: dict[str, str] = field(default_factory=dict)
    digests_checked: int = 0
    records: dict[str, str] = field(default_factory=dict)
    digests_skipped: str | None = None
    signature_key: str | None = None
    signature_error: str | None = None

    @property
    def ok(self) -> bool:
        """Whether the release is complete and every file and digest matches the manifest."""
        return not (self.incomplete or self.signature_error or self.missing or self.extra or self.changed
                    or self.unsafe or self.records)

    def problems(self) -> list[str]:
        """One line per problem, naming the file or record."""
        if self.incomplete:
            return [f"{self.release} is incomplete: no {MANIFEST_NAME} (never finished or half published)"]
        if self.signature_error:
            return [f"signature: {self.signature_error}"]
        return (
            [f"unsafe: {p} ({why})" for p, why in sorted(self.unsafe.items())]
            + [f"missing: {p}" for p in self.missing]
            + [f"extra: {p}" for p in self.extra]
            + [f"changed: {p} ({why})" for p, why in sorted(self.changed.items())]
            + [f"digest: {r} ({why})" for r, why in sorted(self.records.items())]
        )

    def raise_for_problems(self) -> None:
        """Raise :class:`ReleaseVerifyError` (or :class:`IncompleteReleaseError`) unless ok."""
        if self.incomplete:
            raise IncompleteReleaseError(self.problems()[0])
        if not self.ok:
            lines = "\n  ".join(self.problems())
            raise ReleaseVerifyError(f"{self.release} does not match its manifest:\n  {lines}")


def check_files(
    tree: FileTree, expected: dict[str, FileEntry], report: VerifyReport, *,
    ignore: frozenset[str] = frozenset({MANIFEST_NAME, SIGNATURE_NAME}), workers: int | None = None,
    progress: Progress | None = None,
) -> VerifyReport:
    """Compare the files under ``tree`` with ``expected``; fill ``report`` and return it.

    Sizes are compared from the listing; only files of the right size are hashed (``progress``:
    a ``"verify"`` task in bytes, see :func:`~uwlpd.release.hashing.hash_files`).
    """
    sizes, unsafe = tree.listing()
    present = {p: s for p, s in sizes.items() if p not in ignore}
    report.unsafe.update(unsafe)
    report.missing = sorted(set(expected) - set(present) - set(unsafe))
    report.extra = sorted(set(present) - set(expected))
    to_hash: list[str] = []
    for path in sorted(set(expected) & set(present)):
        if present[path] != expected[path].size:
            report.changed[path] = f"size {present[path]} bytes, manifest says {expected[path].size}"
        else:
            to_hash.append(path)

    def unreadable(path: str, exc: OSError) -> None:
        report.changed[path] = f"cannot be read: {exc}"

    hashes = hash_files(tree, to_hash, sizes=present, workers=workers, progress=progress, task="verify",
                        on_error=unreadable)
    for path, entry in hashes.items():
        if entry.sha256 != expected[path].sha256:
            report.changed[path] = "sha256 differs from the manifest"
        elif entry.size != expected[path].size:
            report.changed[path] = f"size {entry.size} bytes, manifest says {expected[path].size}"
    report.checked = len(to_hash)
    return report


@storage_errors
def verify_release(
    release: str | os.PathLike[str] | FileTree, *, workers: int | None = None, progress: Progress | None = None,
    storage_options: dict[str, Any] | None = None, digests: bool = True,
    public_key: str | os.PathLike[str] | None = None,
) -> VerifyReport:
    """Check a release (local directory or fsspec URL) against its manifest.

    With ``public_key``, the signature ``manifest.json.sig`` is checked over the manifest's bytes
    first; a release without one, or whose signature does not hold, fails and nothing else is
    checked. Then every file's size and sha256 is checked, symbolic links and special files are
    reported, and (``digests``) every trial's and calibration's content digest is recomputed from
    the store and compared with the manifest.

    ``progress`` gets a ``"verify"`` task in bytes (the files hashed: when the release is intact,
    ``total`` is the sum of the manifest's file sizes) and then a ``"digests"`` task in records.

    Returns:
        The report; ``report.ok`` tells whether the release is intact, ``report.incomplete``
        that it has no manifest.

    Raises:
        ReleaseNotFoundError: nothing at ``release``. ManifestError: the manifest is invalid.
        SignatureError: the public key cannot be read.
    """
    key = load_public_key(public_key) if public_key is not None else None
    tree = release_tree(release, storage_options)
    report = VerifyReport(release=tree.root)
    try:
        data = read_manifest_bytes(tree)
    except IncompleteReleaseError:
        report.incomplete = True
        return report
    if key is not None:
        report.signature_error = check_signature(data, _signature(tree), key)
        if report.signature_error is not None:
            return report
        report.signature_key = key_id(key)
    manifest: ReleaseManifest = parse_manifest(data, tree.url(MANIFEST_NAME))
    report.version = manifest.version
    logger.info("verify release %s %s: %d files, %d trials", tree.root, manifest.version, len(manifest.files),
                len(manifest.trials))
    check_files(tree, manifest.files, report, workers=workers, progress=progress)
    if not digests:
        report.digests_skipped = "not asked for"
    elif not report.ok:
        report.digests_skipped = "the files do not match the manifest"
    else:
        check_digests(tree, manifest, report, workers=workers or default_workers(), progress=progress,
                      storage_options=storage_options)
    for line in report.problems():
        logger.debug("%s: %s", tree.root, line)
    return report


def _signature(tree: FileTree) -> bytes | None:
    if not tree.remote and os.path.lexists(tree.path(SIGNATURE_NAME)):
        check_regular_file(tree.base, SIGNATURE_NAME)
    return tree.read_bytes(SIGNATURE_NAME) if tree.exists(SIGNATURE_NAME) else None


def check_digests(
    tree: FileTree, manifest: ReleaseManifest, report: VerifyReport, *, workers: int,
    progress: Progress | None = None, storage_options: dict[str, Any] | None = None,
) -> VerifyReport:
    """Recompute every trial's and calibration's digest from the release's store; fill ``report``
    (``progress``: a ``"digests"`` task, see :func:`~uwlpd.release.digest.dataset_digests`)."""
    if tree.remote and manifest.store_format == "hdf5":
        report.digests_skipped = "an HDF5 store is read locally: download the release and verify it there"
        return report
    try:
        with open_dataset(store_url(tree, manifest), storage_options=storage_options) as ds:
            trials, calibrations = dataset_digests(ds.backend, ds.trial_ids, ds.calibration_ids,
                                                   workers=workers, progress=progress)
    except UwlpdError as exc:
        report.records["store"] = f"cannot be read: {exc}"
        return report
    report.digests_checked = len(trials) + len(calibrations)
    _compare("trial", manifest.trials, trials, report)
    _compare("calibration", manifest.calibrations, calibrations, report)
    return report


def _compare(kind: str, expected: dict[str, RecordDigest], found: dict[str, RecordDigest],
             report: VerifyReport) -> None:
    for rid in sorted(set(expected) | set(found)):
        name = f"{kind} {rid}"
        if rid not in found:
            report.records[name] = "in the manifest, not in the store"
        elif rid not in expected:
            report.records[name] = "in the store, not in the manifest"
        elif found[rid] != expected[rid]:
            report.records[name] = _difference(expected[rid], found[rid])


def _difference(expected: RecordDigest, found: RecordDigest) -> str:
    parts: list[str] = []
    arrays = sorted(n for n in set(expected.arrays) | set(found.arrays)
                    if expected.arrays.get(n) != found.arrays.get(n))
    if arrays:
        parts.append("arrays " + ", ".join(arrays))
    if expected.attrs != found.attrs:
        parts.append("attributes")
    if not parts:
        parts.append("record digest")
    return "differs from the manifest: " + "; ".join(parts)
