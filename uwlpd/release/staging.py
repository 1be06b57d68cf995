"""Staging of local release writes: one writer per output, hidden staging, leftovers removed.

``release build`` and a ``release publish`` to a local directory take an exclusive lock on
their output (``.<name>.lock`` beside it, ``flock`` through the dataset lock's
:func:`uwlpd.store.lock.try_lock_file`, so a killed holder releases it at once), remove the
staging an earlier, interrupted run left beside or inside the output, and
write under hidden ``*.partial-<hex>`` names that are renamed into place. The lock file is
removed when the run ends, so a finished run leaves nothing but its output.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import os
import shutil
import socket
import uuid
from collections.abc import Iterator
from pathlib import Path

from uwlpd.errors import ReleaseBusyError
from uwlpd.store.lock import try_lock_file

PARTIAL_INFIX = ".partial-"
"""Staging names are ``.<name>.partial-<hex>``."""

LOCK_SUFFIX = ".lock"
"""The lock of output ``NAME`` is ``.NAME.lock`` beside it."""


def staging_path(path: Path) -> Path:
    """A new hidden staging name for ``path``, beside it: ``.<name>.partial-<hex>``."""
    return path.with_name(f".{path.name}{PARTIAL_INFIX}{uuid.uuid4().hex[:12]}")


def stale_staging(path: Path) -> list[Path]:
    """The staging entries earlier runs left for ``path`` (``.<name>.partial-*`` beside it)."""
    if not path.parent.is_dir():
        return []
    prefix = f".{path.name}{PARTIAL_INFIX}"
    return sorted(p for p in path.parent.iterdir() if p.name.startswith(prefix))


def remove_stale_staging(path: Path) -> list[Path]:
    """Remove what :func:`stale_staging` finds (call it under :func:`output_lock`); return it."""
    found = stale_staging(path)
    for entry in found:
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink(missing_ok=True)
    return found


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a hidden staging file, flushed, then renamed."""
    partial = staging_path(path)
    try:
        with open(partial, "xb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(partial, path)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def staging_directory(path: Path) -> Iterator[Path]:
    """A fresh hidden staging folder for output ``path`` (what an interrupted run left is removed
    first), to fill and rename into place within the block; removed if the block fails. Use it
    under :func:`output_lock`."""
    remove_stale_staging(path)
    tmp = staging_path(path)
    tmp.mkdir()
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


@contextlib.contextmanager
def output_lock(path: Path, what: str = "written") -> Iterator[None]:
    """Hold the exclusive lock of output ``path`` for the block; ``what`` the holder does to it
    (``"built"``, ``"published"``), for the message another process gets.

    Raises:
        ReleaseBusyError: another live process holds it (the message names its pid, host and start).
    """
    lock = path.with_name(f".{path.name}{LOCK_SUFFIX}")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = _acquire(lock, path, what)
    try:
        os.ftruncate(fd, 0)
        stamp = dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
        os.write(fd, f"{what} by pid {os.getpid()} on {socket.gethostname()} since {stamp}".encode())
        yield
    finally:
        with contextlib.suppress(OSError):  # already gone: nothing to remove
            os.unlink(lock)
        os.close(fd)


def _acquire(lock: Path, path: Path, what: str) -> int:
    fd = try_lock_file(str(lock))
    if fd is None:
        raise ReleaseBusyError(f"{path} is being {_read_holder(lock)} (lock {lock}); wait for it to end")
    return fd


def _read_holder(lock: Path) -> str:
    try:
        text = lock.read_bytes()[:200].decode(errors="replace").strip()
    except OSError:
        text = ""
    return text or "written by another process"
