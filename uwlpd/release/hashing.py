"""sha256 of many files in parallel, streamed in blocks, with progress in bytes.

Files are read in blocks of :data:`BLOCK_BYTES` into one reused buffer, so memory does not
grow with file size. ``hashlib`` releases the GIL while it hashes a block, so a thread pool
uses every core. Files are addressed through a :class:`FileTree`: a local directory or any
fsspec location (``s3://bucket/prefix``), so a published release is verified by re-reading
it from where it was put.
"""

from __future__ import annotations

import functools
import hashlib
import os
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, BinaryIO, ParamSpec, TypeVar

from uwlpd.errors import ReleaseStorageError, UwlpdError
from uwlpd.progress import Progress, ProgressTask
from uwlpd.release.manifest import FileEntry
from uwlpd.release.paths import check_relpath, refuse_unsafe, relpath_problem, walk_local

P = ParamSpec("P")
R = TypeVar("R")

STORAGE_LIBRARIES = frozenset({"botocore", "aiobotocore", "aiohttp", "s3fs", "fsspec", "gcsfs", "adlfs",
                               "urllib3", "requests"})
"""Libraries whose exceptions mean the storage could not be reached or read."""


def storage_errors(func: Callable[P, R]) -> Callable[P, R]:
    """Turn storage failures in ``func`` into :class:`ReleaseStorageError` naming its first argument.

    OSErrors and the exceptions of the storage libraries (:data:`STORAGE_LIBRARIES`, e.g. an
    unreachable S3 endpoint) are converted; uwlpd's own errors pass through unchanged.
    """
    @functools.wraps(func)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return func(*args, **kwargs)
        except UwlpdError:
            raise
        except Exception as exc:
            if not isinstance(exc, OSError) and type(exc).__module__.split(".")[0] not in STORAGE_LIBRARIES:
                raise
            where = ", ".join(os.fspath(a) for a in args if isinstance(a, (str, os.PathLike))) or "storage"
            raise ReleaseStorageError(
                f"storage error while working on {where} ({type(exc).__name__}: {exc}); check the paths "
                "or URLs, the credentials and the endpoint (AWS_ENDPOINT_URL or endpoint_url)"
            ) from exc
    return wrapper

BLOCK_BYTES = 1 << 20
"""Bytes read per call while hashing (1 MiB)."""


def default_workers(remote: bool = False) -> int:
    """Threads used for hashing: one per core locally, more for network round trips."""
    cores = os.cpu_count() or 1
    return max(4, 4 * cores) if remote else max(1, cores)


def hash_stream(stream: BinaryIO, block_bytes: int = BLOCK_BYTES) -> FileEntry:
    """sha256 and size of everything left in ``stream``, read ``block_bytes`` at a time."""
    digest = hashlib.sha256()
    size = 0
    buffer = bytearray(block_bytes)
    view = memoryview(buffer)
    readinto = getattr(stream, "readinto", None)
    while True:
        if readinto is not None:
            count = readinto(view)
            if not count:
                break
            digest.update(view[:count])
        else:
            block = stream.read(block_bytes)
            if not block:
                break
            count = len(block)
            digest.update(block)
        size += count
    return FileEntry(sha256=digest.hexdigest(), size=size)


@dataclass(frozen=True)
class FileTree:
    """Files below a root: a local directory or an fsspec URL.

    Attributes:
        root: the directory path or URL as given.
        fs: the fsspec file system, ``None`` for a local directory.
        base: the root's path within ``fs`` (the local path when ``fs`` is ``None``).
    """

    root: str
    fs: Any
    base: str

    @classmethod
    def at(cls, root: str | os.PathLike[str], storage_options: dict[str, Any] | None = None) -> FileTree:
        """The tree at a local path, ``file://`` URL or fsspec URL."""
        text = os.fspath(root)
        if "://" not in text or text.startswith("file://"):
            path = text[len("file://"):] if text.startswith("file://") else text
            return cls(text, None, os.path.abspath(path))
        import fsspec

        fs, base = fsspec.core.url_to_fs(text, **(storage_options or {}))
        return cls(text, fs, base.rstrip("/"))

    @property
    def remote(self) -> bool:
        return self.fs is not None

    def path(self, relpath: str) -> str:
        """Full path (within ``fs``) of a file given relative to the root with ``/``."""
        if self.fs is None:
            return os.path.join(self.base, *relpath.split("/"))
        return f"{self.base}/{relpath}"

    def url(self, relpath: str) -> str:
        """The file's location as a user would write it (for messages)."""
        return f"{self.root.rstrip('/')}/{relpath}"

    def exists(self, relpath: str = "") -> bool:
        """Whether the root (``relpath`` empty) or a file below it exists."""
        target = self.path(relpath) if relpath else self.base
        return os.path.exists(target) if self.fs is None else bool(self.fs.exists(target))

    def listing(self) -> tuple[dict[str, int], dict[str, str]]:
        """Every entry below the root: ``(sizes, unsafe)``.

        ``sizes`` maps each regular file (relative ``/`` path) to its size in bytes; ``unsafe``
        maps each entry a release may not hold (a symbolic link, a special file, a name that
        is not a safe relative path; ``uwlpd.release.paths``) to why. Links are never followed.
        """
        sizes: dict[str, int] = {}
        unsafe: dict[str, str] = {}
        if self.fs is None:
            for rel, size_or_why in walk_local(self.base):
                if isinstance(size_or_why, str):
                    unsafe[rel] = size_or_why
                else:
                    sizes[rel] = size_or_why
            return sizes, unsafe
        found = self.fs.find(self.base, detail=True)
        prefix = self.base + "/"
        for p, info in found.items():
            if not p.startswith(prefix) or info.get("type", "file") != "file":
                continue
            rel = p[len(prefix):]
            problem = relpath_problem(rel)
            if problem is not None:
                unsafe[rel] = f"unsafe name: {problem}"
            else:
                sizes[rel] = int(info.get("size") or 0)
        return sizes, unsafe

    def sizes(self) -> dict[str, int]:
        """Every file below the root (relative ``/`` path) and its size in bytes.

        Raises:
            ReleasePathError: the tree holds a symbolic link, a special file or an unsafe name.
        """
        sizes, unsafe = self.listing()
        refuse_unsafe(self.root, unsafe)
        return sizes

    def open(self, relpath: str) -> BinaryIO:
        """Open a file for reading in binary (a local symbolic link is refused, not followed)."""
        if self.fs is None:
            fd = os.open(self.path(check_relpath(relpath)), os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
            return open(fd, "rb", buffering=0)
        stream: BinaryIO = self.fs.open(self.path(relpath), "rb", block_size=4 * BLOCK_BYTES)
        return stream

    def read_bytes(self, relpath: str) -> bytes:
        """The whole content of a (small) file."""
        with self.open(relpath) as fh:
            return fh.read()

    def hash(self, relpath: str) -> FileEntry:
        """sha256 and size of one file."""
        with self.open(relpath) as fh:
            return hash_stream(fh)


def hash_files(
    tree: FileTree, relpaths: Iterable[str], *, sizes: dict[str, int] | None = None,
    workers: int | None = None, progress: Progress | None = None, task: str = "sha256",
    on_error: Callable[[str, OSError], None] | None = None,
) -> dict[str, FileEntry]:
    """sha256 and size of many files of ``tree`` at once.

    Args:
        tree: where the files are.
        relpaths: the files, relative to the tree's root with ``/``.
        sizes: expected sizes, for the progress total only (without them the total is known at
            the end).
        workers: threads (default :func:`default_workers`).
        progress: called with a ``task`` event in bytes (``unit`` ``"B"``) after each file, the
            file's relative path as ``item``; always from the calling thread, in path order.
        task: the events' task name (``"sha256"``, ``"verify"``).
        on_error: called with a file that cannot be read and the error; the file is left out
            of the result (and of the bytes done). Without it, the first error is raised.

    Returns:
        relative path -> :class:`FileEntry`, sorted by path.
    """
    paths = sorted(relpaths)
    total = sum(sizes.get(p, 0) for p in paths) if sizes is not None else None
    out: dict[str, FileEntry] = {}
    counter = ProgressTask(progress, task, total, "B")
    with ThreadPoolExecutor(max_workers=workers or default_workers(tree.remote)) as pool:
        for path, result in zip(paths, pool.map(lambda p: _hash_or_error(tree, p), paths), strict=True):
            if isinstance(result, OSError):
                if on_error is None:
                    raise result
                on_error(path, result)
                continue
            out[path] = result
            counter.advance(result.size, path)
    counter.finish()
    return out


def _hash_or_error(tree: FileTree, relpath: str) -> FileEntry | OSError:
    try:
        return tree.hash(relpath)
    except OSError as exc:
        return exc
