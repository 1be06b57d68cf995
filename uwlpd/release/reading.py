"""Finding and reading a release: its manifest, its dataset store, the release around a store."""

from __future__ import annotations

import os
import posixpath
from typing import Any

from uwlpd.errors import IncompleteReleaseError, ReleaseNotFoundError
from uwlpd.release.hashing import FileTree, storage_errors
from uwlpd.release.manifest import MANIFEST_NAME, ReleaseManifest, parse_manifest
from uwlpd.release.paths import check_regular_file, check_relpath, inside

ReleaseLocation = str | os.PathLike[str] | FileTree


def release_tree(release: ReleaseLocation, storage_options: dict[str, Any] | None = None) -> FileTree:
    """The :class:`FileTree` of a release given as a path, URL or tree.

    Raises:
        ReleaseNotFoundError: nothing exists there.
    """
    tree = release if isinstance(release, FileTree) else FileTree.at(release, storage_options)
    if not tree.exists():
        raise ReleaseNotFoundError(f"no release at {tree.root}")
    return tree


def read_manifest_bytes(tree: FileTree) -> bytes:
    """The bytes of the release's ``manifest.json``.

    Raises:
        IncompleteReleaseError: the release has no manifest (unfinished or half published).
    """
    if not tree.remote and os.path.islink(tree.path(MANIFEST_NAME)):
        check_regular_file(tree.base, MANIFEST_NAME)
    if not tree.exists(MANIFEST_NAME):
        raise IncompleteReleaseError(
            f"{tree.root} is incomplete: it has no {MANIFEST_NAME} (a release that was never finished "
            "or is half published); build or publish it again"
        )
    return tree.read_bytes(MANIFEST_NAME)


@storage_errors
def read_manifest(release: ReleaseLocation, storage_options: dict[str, Any] | None = None) -> ReleaseManifest:
    """The validated manifest of a release (a directory or fsspec URL).

    Raises:
        ReleaseNotFoundError, IncompleteReleaseError, ManifestError.
    """
    tree = release_tree(release, storage_options)
    return parse_manifest(read_manifest_bytes(tree), tree.url(MANIFEST_NAME))


def store_url(release: ReleaseLocation, manifest: ReleaseManifest | None = None) -> str:
    """Path or URL of the dataset store inside a release (``<release>/dataset.zarr``).

    Raises:
        ReleasePathError: the store is not a relative path inside the release, or (locally) it
            resolves outside the release through a symbolic link.
    """
    tree = release_tree(release)
    manifest = manifest or read_manifest(tree)
    if tree.remote:
        return tree.url(check_relpath(manifest.store))
    return inside(tree.base, manifest.store)


def enclosing_release(dataset_url: str) -> str | None:
    """The release whose store is at ``dataset_url``, if that store sits in a release."""
    text = dataset_url.rstrip("/")
    if "://" in text and not text.startswith("file://"):
        scheme, _, rest = text.partition("://")
        parent = f"{scheme}://{posixpath.dirname(rest)}"
    else:
        path = text[len("file://"):] if text.startswith("file://") else text
        parent = os.path.dirname(os.path.abspath(path))
    tree = FileTree.at(parent)
    return parent if tree.exists(MANIFEST_NAME) else None
