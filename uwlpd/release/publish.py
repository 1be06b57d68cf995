"""``release publish``: put a release on any fsspec target, verify it there, manifest last.

Files are uploaded in parallel; then every file is re-read from the target (size and sha256)
and compared with the manifest; only then are the signature (if the release is signed) and
``manifest.json`` written, in one step each (a rename locally, one PUT on an object store). A
publish that fails or is interrupted leaves no manifest at the target, so readers and
``release verify`` see an incomplete release, never a half one; publishing again completes it.
The local release may hold regular files only: a symbolic link is refused, never uploaded. A
publish to a local directory holds the target's lock (``uwlpd.release.staging``); an object
store has no lock, so publish one release to one prefix from one process at a time.

Credentials and endpoints come from the usual places of the target's fsspec file system (for
``s3://``: ``AWS_ACCESS_KEY_ID``/``AWS_SECRET_ACCESS_KEY`` or a profile, ``AWS_ENDPOINT_URL``
for S3-compatible servers) or from ``storage_options`` (e.g. ``{"endpoint_url": ...}``).
"""

from __future__ import annotations

import contextlib
import os
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from pathlib import Path
from typing import Any

from uwlpd.errors import PublishError, ReleaseExistsError, ReleaseVerifyError
from uwlpd.progress import Progress, ProgressTask
from uwlpd.release.hashing import FileTree, default_workers, storage_errors
from uwlpd.release.manifest import MANIFEST_NAME, SIGNATURE_NAME, ReleaseManifest, parse_manifest
from uwlpd.release.paths import check_regular_file
from uwlpd.release.reading import read_manifest_bytes, release_tree
from uwlpd.release.staging import output_lock, remove_stale_staging, write_atomic
from uwlpd.release.verify import VerifyReport, check_files


@storage_errors
def publish_release(
    release: str | os.PathLike[str], url: str, *, workers: int | None = None, progress: Progress | None = None,
    storage_options: dict[str, Any] | None = None,
) -> VerifyReport:
    """Upload a local release to ``url`` (a directory or fsspec URL such as ``s3://bucket/prefix``).

    Args:
        release: the local release directory (it must have its manifest).
        url: where to put it; the dataset store ends up at ``<url>/dataset.zarr``.
        workers: parallel uploads and remote hashes (default: 4 per core).
        progress: gets an ``"upload"`` task in bytes (each event names the file just uploaded;
            from the calling thread), then the ``"verify"`` task of re-reading the target
            (:func:`~uwlpd.release.verify.check_files`). An exception it raises stops the upload
            as a failed upload does (:class:`PublishError`, no manifest written).
        storage_options: passed to fsspec for the target (credentials, ``endpoint_url``, ...).

    Returns:
        The remote verification report (ok).

    Raises:
        ReleaseExistsError: the target already has a manifest, or files of something else.
        ReleaseVerifyError: the local release does not match its manifest.
        PublishError: an upload failed or the target does not match after upload.
    """
    source = release_tree(release)
    if source.remote:
        raise PublishError(f"{source.root}: publish a local release; download it first")
    data = read_manifest_bytes(source)
    manifest = parse_manifest(data, source.url(MANIFEST_NAME))
    signature = _check_local(source, manifest)
    target = FileTree.at(url, storage_options)
    lock = contextlib.nullcontext() if target.remote else output_lock(Path(target.base), "published")
    with lock:
        fs = _filesystem(target)
        if not target.remote:
            remove_stale_staging(Path(target.path(MANIFEST_NAME)))
        _check_target(target, manifest)
        _upload(source, target, fs, manifest, workers or default_workers(remote=True), progress)
        fs.invalidate_cache()
        report = check_files(target, manifest.files, VerifyReport(release=target.root, version=manifest.version),
                             workers=workers or default_workers(remote=True), progress=progress)
        if not report.ok:
            lines = "\n  ".join(report.problems())
            raise PublishError(f"{target.root} does not match the manifest after upload; manifest.json was not "
                               f"written, so the release stays invisible:\n  {lines}")
        if signature is not None:
            _put_small(target, fs, SIGNATURE_NAME, signature)
        _put_small(target, fs, MANIFEST_NAME, data)
    return report


def _put_small(target: FileTree, fs: Any, relpath: str, data: bytes) -> None:
    """Write a small file at the target in one step: a rename locally, one PUT on an object store."""
    if target.remote:
        fs.pipe_file(target.path(relpath), data)
        if bytes(fs.cat_file(target.path(relpath))) != data:
            raise PublishError(f"{target.url(relpath)} does not read back as written; publish again")
    else:
        write_atomic(Path(target.path(relpath)), data)


def _filesystem(tree: FileTree) -> Any:
    if tree.fs is not None:
        return tree.fs
    from fsspec.implementations.local import LocalFileSystem

    return LocalFileSystem(auto_mkdir=True)


def _check_local(source: FileTree, manifest: ReleaseManifest) -> bytes | None:
    """Check the local release's file set and sizes; return its signature's bytes, if signed.

    Raises:
        ReleasePathError: a symbolic link or special file in the release (never followed).
        ReleaseVerifyError: files missing, extra or of the wrong size.
    """
    sizes = {p: s for p, s in source.sizes().items() if p not in (MANIFEST_NAME, SIGNATURE_NAME)}
    wrong = sorted(set(sizes) ^ set(manifest.files))
    wrong += sorted(p for p in set(sizes) & set(manifest.files) if sizes[p] != manifest.files[p].size)
    if wrong:
        raise ReleaseVerifyError(
            f"{source.root} does not match its manifest ({', '.join(wrong[:5])}"
            f"{' ...' if len(wrong) > 5 else ''}); run uwlpd release verify on it"
        )
    if not os.path.lexists(source.path(SIGNATURE_NAME)):
        return None
    return source.read_bytes(SIGNATURE_NAME)


def _check_target(target: FileTree, manifest: ReleaseManifest) -> None:
    if not target.exists():
        return
    if target.exists(MANIFEST_NAME):
        raise ReleaseExistsError(f"{target.root} already holds a published release ({MANIFEST_NAME}); "
                                 "releases are immutable, publish to a new prefix")
    foreign = sorted(set(target.sizes()) - set(manifest.files) - {SIGNATURE_NAME})
    if foreign:
        raise ReleaseExistsError(
            f"{target.root} holds files that are not part of this release ({', '.join(foreign[:5])}"
            f"{' ...' if len(foreign) > 5 else ''}); publish to an empty prefix"
        )


def _upload(
    source: FileTree, target: FileTree, fs: Any, manifest: ReleaseManifest, workers: int,
    progress: Progress | None,
) -> None:
    total = sum(entry.size for entry in manifest.files.values())
    counter = ProgressTask(progress, "upload", total, "B")
    with ThreadPoolExecutor(max_workers=workers) as pool:
        pending: dict[Future[None], str] = {
            pool.submit(_put_file, fs, source, target, p): p for p in sorted(manifest.files)
        }
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                path = pending.pop(future)
                try:
                    future.result()
                    counter.advance(manifest.files[path].size, path)
                except BaseException as exc:
                    for other in pending:
                        other.cancel()
                    if isinstance(exc, Exception):
                        raise PublishError(
                            f"uploading {path} to {target.url(path)} failed: {exc}; manifest.json was not "
                            "written, so the release stays invisible; publish again to complete it"
                        ) from exc
                    raise


def _put_file(fs: Any, source: FileTree, target: FileTree, relpath: str) -> None:
    """Upload one file; the local file is checked to be a regular file reached without links."""
    fs.put_file(check_regular_file(source.base, relpath), target.path(relpath))
