"""Staging of local release writes: one writer per output, hidden staging, leftovers removed.

``release build`` and a ``release publish`` to a local directory take an exclusive lock on
their output (``.<name>.lock`` beside it, ``flock``, or ``msvcrt.locking`` on Windows, so a
killed holder releases it at once), remove the staging an earlier, interrupted run left beside or inside the output, and
write under hidden ``*.partial-<hex>`` names that are renamed into place. The lock file is
removed when the run ends, so a finished run leaves nothing but its output.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import os
import shutil
import socket
import sys
import uuid
from collections.abc import Iterator
from pathlib import Path

from uwlpd.errors import ReleaseBusyError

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
        with contextlib.suppress(OSError):  # Windows cannot remove an open file: it is left, unlocked
            os.unlink(lock)
        os.close(fd)


def _acquire(lock: Path, path: Path, what: str) -> int:
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            _lock_fd(fd)
        except OSError:
            holder = _read_holder(fd)
            os.close(fd)
            raise ReleaseBusyError(f"{path} is being {holder} (lock {lock}); wait for it to end") from None
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)  # the previous holder removed this file as we opened it: take the new one


def _lock_fd(fd: int) -> None:
    """Take an exclusive, non-blocking lock on ``fd``; raise ``OSError`` if another process holds it."""
    if sys.platform == "win32":
        import msvcrt

        msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
    else:
        import fcntl

        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)


def _read_holder(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        text = os.read(fd, 200).decode(errors="replace").strip()
    except OSError:
        text = ""
    return text or "written by another process"
