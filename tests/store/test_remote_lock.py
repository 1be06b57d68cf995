"""One writer at a time on object stores: the lock object, its lease, takeover of a dead writer's."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import time
import uuid
import warnings

import fsspec
import pytest

import uwlpd
from uwlpd.errors import DatasetLockedError, UnlockedDatasetWarning
from uwlpd.store import remote_lock
from uwlpd.store.lock import acquire_lock, holder
from uwlpd.store.remote_lock import acquire_remote, lock_url

from ..conftest import make_robot


@pytest.fixture(params=["memory", "s3"])
def url(request: pytest.FixtureRequest) -> str:
    if request.param == "memory":
        return f"memory://locks-{uuid.uuid4().hex[:8]}/ds.zarr"
    bucket = request.getfixturevalue("bucket")
    return f"{bucket}/data/ds.zarr"


def _try_lock(url: str, queue: mp.Queue[str]) -> None:
    try:
        with acquire_lock(url):
            queue.put("locked")
    except DatasetLockedError as exc:
        queue.put(f"refused: {exc}")


def test_a_second_process_is_refused_while_the_first_holds_the_lock(bucket: str) -> None:
    url = f"{bucket}/ds.zarr"
    ctx = mp.get_context("spawn")
    with acquire_lock(url) as lock:
        assert lock.fresh and lock.path == f"{bucket}/.ds.zarr.uwlpd-lock"
        info = holder(url)
        assert info is not None and info["pid"] == os.getpid() and info["token"] == lock.token
        queue: mp.Queue[str] = ctx.Queue()
        child = ctx.Process(target=_try_lock, args=(url, queue))
        child.start()
        answer = queue.get(timeout=60)
        child.join(timeout=60)
        assert answer.startswith(f"refused: {url} is being written by pid {os.getpid()}"), answer
    assert holder(url) is None and not fsspec.filesystem("s3").exists(lock_url(url))
    child = ctx.Process(target=_try_lock, args=(url, queue))
    child.start()
    assert queue.get(timeout=60) == "locked"
    child.join(timeout=60)


def test_shared_in_process_joined_by_token_and_released(url: str) -> None:
    fs, path = fsspec.core.url_to_fs(lock_url(url))
    with acquire_lock(url) as outer:
        with acquire_lock(url) as inner:
            assert not inner.fresh and inner.token == outer.token
        assert fs.exists(path)
        with acquire_lock(url, token=outer.token) as joined:  # a worker of the same run
            assert joined.token == outer.token
    assert not fs.exists(path)
    with pytest.raises(DatasetLockedError, match="no longer holds"):
        acquire_lock(url, token=outer.token)


def test_waiting_gives_up_with_the_holders_name(url: str) -> None:
    fs, path = fsspec.core.url_to_fs(lock_url(url))
    other = {"pid": 4242, "host": "elsewhere", "since": "2026-01-01T00:00:00Z",
             "renewed": time.strftime("%Y-%m-%dT%H:%M:%S.000000Z", time.gmtime()), "token": "t"}
    fs.pipe_file(path, json.dumps(other).encode())
    start = time.monotonic()
    with pytest.raises(DatasetLockedError, match=r"pid 4242 on elsewhere since 2026-01-01T00:00:00Z \(waited 1 s\)"):
        acquire_remote(url, wait_s=1.0)
    assert time.monotonic() - start >= 1.0
    assert json.loads(fs.cat_file(path)) == other  # a live lease is never touched


def test_a_dead_writers_lease_is_taken_over(url: str) -> None:
    fs, path = fsspec.core.url_to_fs(lock_url(url))
    dead = {"pid": 1, "host": "gone", "since": "2026-01-01T00:00:00Z", "renewed": "2026-01-01T00:00:00.000000Z",
            "token": "old"}
    fs.pipe_file(path, json.dumps(dead).encode())
    with acquire_lock(url) as lock:
        assert lock.fresh and lock.took_over == dead
        assert json.loads(fs.cat_file(path))["token"] == lock.token


def test_the_holder_renews_its_lease(url: str, monkeypatch: pytest.MonkeyPatch) -> None:
    lease = acquire_remote(url, 0.0, lease_s=0.4)
    assert lease is not None
    try:
        fs, path = fsspec.core.url_to_fs(lock_url(url))
        first = json.loads(fs.cat_file(path))["renewed"]
        time.sleep(0.8)  # two lease lengths: unrenewed, it would have expired
        info = json.loads(fs.cat_file(path))
        assert info["renewed"] > first and info["token"] == lease.token
        with pytest.raises(DatasetLockedError):
            acquire_remote(url, 0.0, lease_s=0.4)
    finally:
        lease.release()


def test_writers_take_the_remote_lock(url: str) -> None:
    with uwlpd.create_dataset(url, {"name": "remote"}) as writer:
        writer.add_trial(*make_robot("r0"))
        info = holder(url)
        assert info is not None and info["pid"] == os.getpid()
        with pytest.raises(DatasetLockedError):
            acquire_remote(url, 0.0)
    assert holder(url) is None
    with uwlpd.open_dataset(url) as ds:
        assert ds.trial_ids == ["r0"]


def test_a_store_without_conditional_create_is_written_unlocked_with_a_warning(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from fsspec.implementations.memory import MemoryFileSystem

    original = MemoryFileSystem.pipe_file

    def no_create(self: MemoryFileSystem, path: str, value: bytes, mode: str = "overwrite", **kw: object) -> None:
        if mode == "create":
            raise NotImplementedError("no conditional writes")
        original(self, path, value, **kw)

    monkeypatch.setattr(MemoryFileSystem, "pipe_file", no_create)
    url = f"memory://nolock-{uuid.uuid4().hex[:8]}/ds.zarr"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        lock = acquire_lock(url)
    assert lock.path is None and not lock.fresh
    assert [w.category for w in caught] == [UnlockedDatasetWarning]
    assert "no conditional create" in str(caught[0].message) and url in str(caught[0].message)
    assert remote_lock.remote_holder(url) is None
