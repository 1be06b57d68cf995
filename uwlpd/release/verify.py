"""Checking a release against its manifest: every file's size and sha256, nothing missing or extra."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

from uwlpd.errors import IncompleteReleaseError, ReleaseVerifyError
from uwlpd.release.hashing import FileTree, hash_files, storage_errors
from uwlpd.release.manifest import MANIFEST_NAME, FileEntry, ReleaseManifest, parse_manifest
from uwlpd.release.reading import read_manifest_bytes, release_tree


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
    """

    release: str
    incomplete: bool = False
    version: str | None = None
    checked: int = 0
    missing: list[str] = field(default_factory=list)
    extra: list[str] = field(default_factory=list)
    changed: dict[str, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Whether the release is complete and every file matches the manifest."""
        return not (self.incomplete or self.missing or self.extra or self.changed)

    def problems(self) -> list[str]:
        """One line per problem, naming the file."""
        if self.incomplete:
            return [f"{self.release} is incomplete: no {MANIFEST_NAME} (never finished or half published)"]
        return (
            [f"missing: {p}" for p in self.missing]
            + [f"extra: {p}" for p in self.extra]
            + [f"changed: {p} ({why})" for p, why in sorted(self.changed.items())]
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
    ignore: frozenset[str] = frozenset({MANIFEST_NAME}), workers: int | None = None, progress: bool = True,
) -> VerifyReport:
    """Compare the files under ``tree`` with ``expected``; fill ``report`` and return it.

    Sizes are compared from the listing; only files of the right size are hashed.
    """
    present = {p: s for p, s in tree.sizes().items() if p not in ignore}
    report.missing = sorted(set(expected) - set(present))
    report.extra = sorted(set(present) - set(expected))
    to_hash: list[str] = []
    for path in sorted(set(expected) & set(present)):
        if present[path] != expected[path].size:
            report.changed[path] = f"size {present[path]} bytes, manifest says {expected[path].size}"
        else:
            to_hash.append(path)

    def unreadable(path: str, exc: OSError) -> None:
        report.changed[path] = f"cannot be read: {exc}"

    hashes = hash_files(tree, to_hash, sizes=present, workers=workers, progress=progress, desc="verify",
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
    release: str | os.PathLike[str] | FileTree, *, workers: int | None = None, progress: bool = True,
    storage_options: dict[str, Any] | None = None,
) -> VerifyReport:
    """Check every file of a release (local directory or fsspec URL) against its manifest.

    Returns:
        The report; ``report.ok`` tells whether the release is intact, ``report.incomplete``
        that it has no manifest.

    Raises:
        ReleaseNotFoundError: nothing at ``release``. ManifestError: the manifest is invalid.
    """
    tree = release_tree(release, storage_options)
    report = VerifyReport(release=tree.root)
    try:
        data = read_manifest_bytes(tree)
    except IncompleteReleaseError:
        report.incomplete = True
        return report
    manifest: ReleaseManifest = parse_manifest(data, tree.url(MANIFEST_NAME))
    report.version = manifest.version
    return check_files(tree, manifest.files, report, workers=workers, progress=progress)
