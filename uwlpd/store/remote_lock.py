"""One writer at a time on object stores: a lock object made by conditional create, kept by a lease.

An fsspec dataset's lock is an object beside it (``<parent>/.<name>.uwlpd-lock``), created with
the store's conditional create (fsspec ``mode="create"``; S3 ``PutObject`` with
``If-None-Match: *``), so of two writers that start together exactly one creates it. The holder
writes its pid, host, start time, token and a ``renewed`` time into it, and a thread renews that
time every :data:`LEASE_S` / 4 seconds; a lock object not renewed for :data:`LEASE_S` belongs to a
writer that died without releasing it, and the next writer deletes it and creates its own (the
dead holder is reported as taken over). Releasing deletes the object.

The lease compares the lock's ``renewed`` time with this host's clock, so the writers' clocks must
agree to well within :data:`LEASE_S` (NTP does). A store without conditional create (fsspec
raises for ``mode="create"``) gives no lock: the writer goes on unlocked with a
:class:`~uwlpd.errors.UnlockedDatasetWarning` (docs/reliability.md).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import os
import posixpath
import socket
import sys
import threading
import time
import uuid
import warnings
from dataclasses import dataclass, field
from typing import Any

from uwlpd.errors import DatasetLockedError, UnlockedDatasetWarning
from uwlpd.store import layout
from uwlpd.store.remote import StorageOptions, url_to_fs

LEASE_S = 60.0
"""Seconds a lock object stays valid without renewal; its holder renews it every quarter of this."""

POLL_S = 0.5
"""How often a waiting writer tries the lock object again, s."""

_TIME_FORMAT = "%Y-%m-%dT%H:%M:%S.%fZ"


def lock_url(url: str) -> str:
    """The lock object of the remote dataset at ``url``: ``<parent>/.<name>.uwlpd-lock``."""
    parent, name = posixpath.split(url.rstrip("/"))
    return f"{parent}/.{name}{layout.LOCK_SUFFIX}"


@dataclass
class RemoteLease:
    """A held lock object and the thread renewing it.

    Attributes:
        url: the lock object's URL.
        token: the run's token (worker processes join with it).
        took_over: what the lock object said about a holder whose lease had run out.
    """

    url: str
    token: str
    took_over: dict[str, Any] | None = None
    lease_s: float = LEASE_S
    _fs: Any = None
    _path: str = ""
    _since: str = ""
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None

    def start(self) -> None:
        """Renew the lease from a daemon thread until :meth:`release`."""
        self._thread = threading.Thread(target=self._renew_loop, name=f"uwlpd-lease {self.url}", daemon=True)
        self._thread.start()

    def _renew_loop(self) -> None:
        while not self._stop.wait(self.lease_s / 4):
            with contextlib.suppress(Exception):  # a missed renewal is retried; a quarter lease is slack
                if _read(self._fs, self._path).get("token") == self.token:
                    self._fs.pipe_file(self._path, _info(self.token, self._since))

    def release(self) -> None:
        """Stop renewing and delete the lock object (if it is still this run's)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        with contextlib.suppress(FileNotFoundError):
            if _read(self._fs, self._path).get("token") == self.token:
                self._fs.rm_file(self._path)


def acquire_remote(url: str, wait_s: float, *, lease_s: float = LEASE_S,
                   storage_options: StorageOptions | None = None) -> RemoteLease | None:
    """Take the lock object of the remote dataset at ``url`` (``storage_options``: of its fsspec
    file system, the dataset's own).

    Returns:
        The held lease, or ``None`` when the store offers no conditional create (a warning says so).

    Raises:
        DatasetLockedError: another writer holds a live lease (after ``wait_s``).
    """
    target = lock_url(url)
    fs, path = url_to_fs(target, storage_options)
    token, since = uuid.uuid4().hex, _now()
    deadline = time.monotonic() + max(0.0, wait_s)
    took_over: dict[str, Any] | None = None
    while True:
        try:
            fs.pipe_file(path, _info(token, since), mode="create")
            if took_over is None or _still_ours(fs, path, token):
                break
            continue  # another writer took the same dead lease over at the same moment, and won
        except FileExistsError:
            pass
        except (NotImplementedError, TypeError, ValueError) as exc:
            warnings.warn(UnlockedDatasetWarning(
                f"{url}: this store offers no conditional create ({type(exc).__name__}), so the dataset is not "
                "locked; run one writer at a time on it"), stacklevel=3)
            return None
        info = _read(fs, path)
        if info and _expired(info, lease_s):
            with contextlib.suppress(FileNotFoundError):
                fs.rm_file(path)
            took_over = info
            continue
        if time.monotonic() >= deadline:
            raise locked_error(url, target, info, wait_s)
        time.sleep(POLL_S)
    lease = RemoteLease(target, token, took_over, lease_s, fs, path, since)
    lease.start()
    return lease


def remote_holder(url: str, storage_options: StorageOptions | None = None) -> dict[str, Any] | None:
    """What the lock object of ``url`` says about its holder; ``None`` if there is none or it expired."""
    fs, path = url_to_fs(lock_url(url), storage_options)
    info = _read(fs, path)
    return info if info and not _expired(info, LEASE_S) else None


def join_remote(url: str, token: str, storage_options: StorageOptions | None = None) -> None:
    """Check that the run holding ``url``'s lock object has ``token`` (a worker joining its run).

    Raises:
        DatasetLockedError: no live lock object, or one of another run.
    """
    info = remote_holder(url, storage_options)
    if info is None or info.get("token") != token:
        who = "nobody" if info is None else f"pid {info.get('pid', '?')} on {info.get('host', '?')}"
        raise DatasetLockedError(f"{url}: the run this worker belongs to no longer holds the dataset's lock "
                                 f"(it is held by {who}); nothing was written", info or {})


def locked_error(url: str, lock: str, info: dict[str, Any], wait_s: float) -> DatasetLockedError:
    """The error of a writer that found the dataset locked by ``info``'s holder."""
    waited = f" (waited {wait_s:g} s)" if wait_s > 0 else ""
    return DatasetLockedError(
        f"{url} is being written by pid {info.get('pid', '?')} on {info.get('host', '?')} since "
        f"{info.get('since', '?')}{waited}; one writer at a time: wait for it to finish, or pass "
        f"--wait SECONDS to wait for it (lock file {lock})", info,
    )


def _still_ours(fs: Any, path: str, token: str) -> bool:
    """After a takeover: whether the lock object is still ours a moment later. Two writers that both
    found the lease expired may both delete and create; the one whose object survives wins."""
    time.sleep(2 * POLL_S)
    return _read(fs, path).get("token") == token


def _now() -> str:
    return dt.datetime.now(dt.UTC).strftime(_TIME_FORMAT)


def _info(token: str, since: str) -> bytes:
    return json.dumps({
        "pid": os.getpid(), "host": socket.gethostname(), "since": since[:19] + "Z", "renewed": _now(),
        "token": token, "command": " ".join(sys.argv)[:500],
    }).encode()


def _read(fs: Any, path: str) -> dict[str, Any]:
    """The lock object's JSON; empty if it is absent or unreadable."""
    try:
        info = json.loads(fs.cat_file(path))
    except (FileNotFoundError, ValueError):
        return {}
    return info if isinstance(info, dict) else {}


def _expired(info: dict[str, Any], lease_s: float) -> bool:
    try:
        renewed = dt.datetime.strptime(str(info.get("renewed")), _TIME_FORMAT).replace(tzinfo=dt.UTC)
    except ValueError:
        return True  # not a lease this uwlpd wrote, or garbled: nobody renews it
    return (dt.datetime.now(dt.UTC) - renewed).total_seconds() > lease_s
