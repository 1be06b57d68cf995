"""One writer at a time: an exclusive lock on a local dataset, held for a writer's whole run.

The lock is a file beside the dataset (:func:`uwlpd.store.layout.lock_path`,
``.<name>.uwlpd-lock``) locked with ``flock``: the kernel releases it when its holder exits,
however it exits, so the lock of a killed writer is free at once and the next writer takes it
over (the file still names the dead holder; :attr:`DatasetLock.took_over` reports it). The
holder writes its pid, host, start time and a random token into the file, and unlinks the file
when it releases the lock, so a dataset that nobody writes has no lock file.

A process that holds a dataset's lock may open more writers on it (they share the lock). The
worker processes of a run (``uwlpd ingest --workers``, Dask) do not take the lock: they join the
run's lock with its token (:func:`acquire_lock` ``token=``), which fails unless that lock is
still held with that token.

Whoever takes the lock afresh removes what interrupted writes left behind
(:func:`uwlpd.store.leftovers.remove_leftovers`) before writing anything.

Remote (fsspec) datasets are locked by a lock object made with the store's conditional create
and kept alive by a lease (:mod:`uwlpd.store.remote_lock`); a store without conditional create
is written unlocked, with a warning (docs/reliability.md).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import fcntl
import json
import os
import socket
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any

from uwlpd.errors import DatasetLockedError
from uwlpd.store import layout
from uwlpd.store.backend import is_remote, local_path
from uwlpd.store.leftovers import remove_leftovers
from uwlpd.store.remote import StorageOptions, options_dict, storage_access
from uwlpd.store.remote_lock import RemoteLease, acquire_remote, join_remote, lock_url, remote_holder

POLL_S = 0.05
"""How often a waiting writer tries the lock again, s."""


@dataclass
class _Held:
    fd: int
    token: str
    count: int
    lease: RemoteLease | None = None


_held: dict[str, _Held] = {}
_registry = threading.Lock()


@dataclass
class DatasetLock:
    """A writer's share of a dataset's lock; :meth:`release` (or leaving ``with``) gives it up.

    Attributes:
        url: the dataset.
        path: the lock file, or a remote dataset's lock object (``None``: a remote dataset whose
            store offers no conditional create, not locked).
        token: the run's token; worker processes join the lock with it.
        fresh: this call took the lock (not shared with a writer of this process, not joined).
        took_over: what the lock file said about a previous holder that died holding it.
        removed: leftovers of interrupted writes removed on taking the lock.
    """

    url: str
    path: str | None
    token: str
    fresh: bool = False
    took_over: dict[str, Any] | None = None
    removed: list[str] = field(default_factory=list)
    _owned: bool = True

    def release(self) -> None:
        """Give this share of the lock up; the last share of the process unlocks and removes the file."""
        if not self._owned or self.path is None:
            self._owned = False
            return
        self._owned = False
        with _registry:
            held = _held.get(self.path)
            if held is None:
                return
            held.count -= 1
            if held.count > 0:
                return
            del _held[self.path]
            if held.lease is not None:
                held.lease.release()
                return
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.path)  # before unlocking: a waiter that locked the old file retries
            os.close(held.fd)

    def __enter__(self) -> DatasetLock:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.release()


def acquire_lock(url: str | os.PathLike[str], *, wait_s: float = 0.0, token: str | None = None,
                 storage_options: StorageOptions | None = None) -> DatasetLock:
    """Take the lock of the dataset at ``url`` (which need not exist yet).

    Args:
        url: dataset path or URL.
        wait_s: how long to wait for another writer to finish, s (0: fail at once).
        token: join the lock that a run holds with this token (its worker processes) instead of
            taking it.
        storage_options: of a remote URL's fsspec file system (:mod:`uwlpd.store.remote`).

    Raises:
        StorageAccessError: a remote store refused access or could not be reached.
        DatasetLockedError: another process holds the lock (after ``wait_s``), or ``token`` is
            not the token of the lock now held.
    """
    url = os.fspath(url)
    if is_remote(url):
        with storage_access(url):
            return _acquire_remote(url, wait_s, token, options_dict(storage_options))
    path = layout.lock_path(local_path(url))
    shared = _share(url, path, token)
    if shared is not None:
        return shared
    if token is not None:
        return _join(url, path, token)
    deadline = time.monotonic() + max(0.0, wait_s)
    while True:
        fd = try_lock_file(path)
        if fd is not None:
            break
        if time.monotonic() >= deadline:
            raise _locked(url, path, wait_s)
        time.sleep(POLL_S)
    previous = _read_info_fd(fd)
    lock = DatasetLock(url, path, uuid.uuid4().hex, fresh=True, took_over=previous or None)
    _write_info(fd, lock.token)
    with _registry:
        _held[path] = _Held(fd, lock.token, 1)
    try:
        lock.removed = remove_leftovers(url)
    except BaseException:
        lock.release()
        raise
    return lock


def _share(url: str, path: str, token: str | None) -> DatasetLock | None:
    """A share of the lock this process already holds on ``path`` (with ``token``, if given)."""
    with _registry:
        held = _held.get(path)
        if held is not None and (token is None or token == held.token):
            held.count += 1
            return DatasetLock(url, path, held.token)
    return None


def _acquire_remote(url: str, wait_s: float, token: str | None, storage_options: dict[str, Any]) -> DatasetLock:
    """:func:`acquire_lock` for an fsspec URL: the lock object and its lease."""
    path = lock_url(url)
    shared = _share(url, path, token)
    if shared is not None:
        return shared
    if token is not None:
        join_remote(url, token, storage_options)
        return DatasetLock(url, path, token, _owned=False)
    lease = acquire_remote(url, wait_s, storage_options=storage_options)
    if lease is None:
        return DatasetLock(url, None, uuid.uuid4().hex, _owned=False)
    with _registry:
        _held[path] = _Held(-1, lease.token, 1, lease)
    return DatasetLock(url, path, lease.token, fresh=True, took_over=lease.took_over)


def holder(url: str | os.PathLike[str], storage_options: StorageOptions | None = None) -> dict[str, Any] | None:
    """What the lock file of ``url`` says about the writer holding it; ``None`` if nobody does."""
    url = os.fspath(url)
    if is_remote(url):
        with storage_access(url):
            return remote_holder(url, options_dict(storage_options))
    path = layout.lock_path(local_path(url))
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return None
    try:
        if _probe_free(fd):
            return None
        return _read_info_fd(fd)
    finally:
        os.close(fd)


def try_lock_file(path: str) -> int | None:
    """An fd holding ``flock(LOCK_EX)`` on the file now at ``path``, or ``None`` if it is held.

    The one way uwlpd locks a file (datasets here, release outputs in ``uwlpd.release.staging``):
    the kernel frees the lock when its holder dies, and a file its holder removed as it let go
    is never mistaken for the live one (the inode is compared after locking)."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)  # the holder removed the file as it released it: lock the new one


def _probe_free(fd: int) -> bool:
    """Whether nobody holds the lock on ``fd``'s file (a shared lock is taken and dropped)."""
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    fcntl.flock(fd, fcntl.LOCK_UN)
    return True


def _join(url: str, path: str, token: str) -> DatasetLock:
    info: dict[str, Any] = {}
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        raise DatasetLockedError(f"{url}: the run this worker belongs to no longer holds the dataset's lock "
                                 f"({path} is gone); nothing was written") from None
    try:
        info = _read_info_fd(fd, retries=10)
        free = _probe_free(fd)
    finally:
        os.close(fd)
    if free or info.get("token") != token:
        who = "nobody" if free else f"pid {info.get('pid', '?')} on {info.get('host', '?')}"
        raise DatasetLockedError(f"{url}: the run this worker belongs to no longer holds the dataset's lock "
                                 f"(it is held by {who}); nothing was written", info)
    return DatasetLock(url, path, token, _owned=False)


def _locked(url: str, path: str, wait_s: float) -> DatasetLockedError:
    info: dict[str, Any] = {}
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        pass
    else:
        try:
            info = _read_info_fd(fd, retries=10)
        finally:
            os.close(fd)
    waited = f" (waited {wait_s:g} s)" if wait_s > 0 else ""
    return DatasetLockedError(
        f"{url} is being written by pid {info.get('pid', '?')} on {info.get('host', '?')} since "
        f"{info.get('since', '?')}{waited}; one writer at a time: wait for it to finish, or pass "
        f"--wait SECONDS to wait for it (lock file {path})", info,
    )


def _read_info_fd(fd: int, retries: int = 0) -> dict[str, Any]:
    """The JSON in the lock file (empty while a new holder has not written it yet)."""
    for attempt in range(retries + 1):
        raw = os.pread(fd, 1 << 16, 0)
        try:
            info = json.loads(raw) if raw else {}
        except ValueError:
            info = {}
        if isinstance(info, dict) and (info or attempt == retries):
            return info
        time.sleep(POLL_S)
    return {}


def _write_info(fd: int, token: str) -> None:
    info = {
        "pid": os.getpid(), "host": socket.gethostname(),
        "since": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "token": token, "command": " ".join(sys.argv)[:500],
    }
    data = json.dumps(info).encode()
    os.ftruncate(fd, 0)
    os.pwrite(fd, data, 0)
