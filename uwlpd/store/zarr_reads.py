"""Reading frames of a local sharded Zarr v3 array (:mod:`uwlpd.store.zarr_direct`), in parallel.

A read is planned first: each frame is one inner chunk (or one row of a chunk) of one shard
file. The chunks a shard gives are read with one ``preadv`` of the byte range they span
(chunks that may be plain copies land straight in the output array, the rest in a scratch
buffer), then each chunk's crc32c is checked and it is decoded into its place in the output
with :func:`~uwlpd.store.zarr_direct.decode_chunk`. A read of at least
:data:`PARALLEL_MIN_BYTES` stored bytes is cut into units of consecutive chunks, a few per read thread,
which the calling thread and a per-process pool of threads take in turn. preadv, crc32c (the
``crc32c`` package) and the blosc, lz4 and zstd decoders of numcodecs release the GIL, so the
units run on separate cores; a thread takes the next unit when it is done with one, so threads
that the system does not schedule leave their work to the others. Smaller reads (one random
frame) run on the calling thread alone.

Threads per read: :func:`read_threads` (the CPUs this process may run on, or the environment
variable :data:`READ_THREADS_ENV`, or :func:`set_read_threads`).
"""

from __future__ import annotations

import itertools
import os
import threading
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from concurrent.futures import wait as wait_all
from dataclasses import dataclass, field

import numpy as np

from uwlpd.errors import ReadThreadsError
from uwlpd.store.zarr_direct import ShardLayout, corrupt, decode_chunk, open_committed, shard_index

READ_THREADS_ENV = "UWLPD_READ_THREADS"
"""Environment variable: threads that decode one read (a positive integer; 1: no pool)."""

PARALLEL_MIN_BYTES = 1 << 20
"""Reads of fewer stored bytes than this run on the calling thread (labels: ~10 kB a frame,
decoded by lz4 faster than a second thread would start)."""

UNITS_PER_THREAD = 4
"""A parallel read is cut into this many units of consecutive chunks per read thread."""

MAX_OPEN_SHARDS = 64
"""A read of more shards than this opens, reads and closes them this many at a time."""

_IOV_MAX = 1024

_scratch = threading.local()
_pool_lock = threading.Lock()
_pool: tuple[int, int, ThreadPoolExecutor] | None = None
"""(process id, workers, pool): a pool made before a fork has no threads in the child."""
_threads: int | None = None
_cpus: tuple[int, int] | None = None
"""(process id, CPUs it may run on), found once per process."""


# --- threads ---------------------------------------------------------------------------------


def read_threads() -> int:
    """Threads that decode one read: :func:`set_read_threads`'s, else :data:`READ_THREADS_ENV`'s,
    else the CPUs this process may run on.

    Raises:
        ReadThreadsError: the environment variable is not a positive integer.
    """
    global _cpus
    if _threads is not None:
        return _threads
    value = os.environ.get(READ_THREADS_ENV, "").strip()
    if not value and _cpus is not None and _cpus[0] == os.getpid():
        return _cpus[1]
    if value:
        if not value.isdigit() or int(value) < 1:
            raise ReadThreadsError(f"{READ_THREADS_ENV}={value!r} is not a positive number of threads")
        return int(value)
    try:
        cpus = max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        cpus = max(1, os.cpu_count() or 1)
    _cpus = (os.getpid(), cpus)
    return cpus


def set_read_threads(threads: int | None) -> None:
    """Set the threads that decode one read (``None``: back to the default of :func:`read_threads`).

    Raises:
        ReadThreadsError: ``threads`` is not a positive integer.
    """
    global _threads
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
        raise ReadThreadsError(f"read threads must be a positive integer, not {threads!r}")
    _threads = threads


def _executor(workers: int) -> ThreadPoolExecutor:
    """The process's pool of ``workers`` threads (made afresh after a fork or a new count)."""
    global _pool
    with _pool_lock:
        pid = os.getpid()
        if _pool is not None and _pool[:2] == (pid, workers):
            return _pool[2]
        if _pool is not None and _pool[0] == pid:
            _pool[2].shutdown(wait=False)
        pool = ThreadPoolExecutor(workers, thread_name_prefix="uwlpd-read")
        _pool = (pid, workers, pool)
        return pool


# --- planning --------------------------------------------------------------------------------


@dataclass
class _Chunk:
    """One stored inner chunk to read: where it is, where it decodes to, which rows go where.

    Attributes:
        offset, nbytes: its bytes in the shard file.
        dest: chunk-shaped, C-contiguous; a slice of the output where its frames are consecutive.
        copies: ``(row of dest, frame of the output)`` to copy once it is decoded.
    """

    offset: int
    nbytes: int
    dest: np.ndarray
    copies: list[tuple[int, int]] = field(default_factory=list)


@dataclass
class _Shard:
    """An open shard file and the chunks to read from it, in file order."""

    fd: int
    path: str
    chunks: list[_Chunk]


def read_frames(layout: ShardLayout, frames: Sequence[int]) -> np.ndarray:
    """Frames ``frames`` (valid, non-negative indices in any order, repeats allowed).

    Returns:
        Array of shape ``(len(frames), *shape[1:])`` and the layout's dtype.

    Raises:
        CorruptDataError: a shard file is damaged, or missing although committed.
    """
    out = np.empty((len(frames), *layout.shape[1:]), dtype=layout.dtype)
    if len(frames) == 1 and layout.chunk_frames == 1:
        _read_one(layout, frames[0], out)
        return out
    by_shard: dict[int, list[tuple[int, int]]] = {}
    for k, frame in enumerate(frames):
        by_shard.setdefault(frame // layout.shard_frames, []).append((k, frame))
    shards = list(by_shard.items())
    for start in range(0, len(shards), MAX_OPEN_SHARDS):
        _read_shards(layout, shards[start:start + MAX_OPEN_SHARDS], out)
    return out


def read_frame(layout: ShardLayout, frame: int) -> np.ndarray:
    """One frame (a valid, non-negative index): array of shape ``shape[1:]``."""
    if layout.chunk_frames != 1:
        return read_frames(layout, range(frame, frame + 1)).reshape(layout.shape[1:])
    out = np.empty(layout.chunk_shape, dtype=layout.dtype)
    _read_one(layout, frame, out)
    return out.reshape(layout.shape[1:])


def _read_one(layout: ShardLayout, frame: int, out: np.ndarray) -> None:
    """One frame of one-frame chunks (a random read): a plain copy comes with one ``preadv``."""
    shard, j = divmod(frame, layout.shard_frames)
    opened = open_committed(layout, shard)
    if opened is None:
        out[...] = layout.fill_value
        return
    fd, path, st = opened
    try:
        span = shard_index(layout, fd, path, st)[j]
        if span is None:
            out[...] = layout.fill_value
        else:
            _read_chunk(layout, fd, path, span[0], span[1], out)
    finally:
        os.close(fd)


def _read_chunk(layout: ShardLayout, fd: int, path: str, offset: int, nbytes: int, out: np.ndarray) -> None:
    """Read, check and decode the one chunk at ``offset`` into ``out`` (the chunk's shape): what
    :func:`_read_group` does for one chunk, with less bookkeeping (a random frame's path)."""
    parts = layout.codec.plain_parts(nbytes, out)
    data: memoryview | None = None
    if parts is None:
        data = _buffer(nbytes)
        buffers: list[memoryview | bytearray] = [data]
    else:
        buffers = [b for b in (parts[0], out.data.cast("B"), parts[1]) if len(b)]
    if os.preadv(fd, buffers, offset) != nbytes:  # a short read: read the rest, or say where the file ends
        _preadv_all(fd, path, buffers, offset)
    if parts is not None:
        data = _check_plain(layout, path, nbytes, out, parts)
    if data is not None:
        decode_chunk(layout, path, data, out)


def _read_shards(layout: ShardLayout, shards: list[tuple[int, list[tuple[int, int]]]], out: np.ndarray) -> None:
    opened: list[_Shard] = []
    try:
        for shard, wanted in shards:
            planned = _plan_shard(layout, shard, wanted, out)
            if planned is not None:
                opened.append(planned)
        _run(layout, opened, out)
    finally:
        for planned in opened:
            os.close(planned.fd)


def _plan_shard(layout: ShardLayout, shard: int, wanted: list[tuple[int, int]], out: np.ndarray) -> _Shard | None:
    """Open shard ``shard`` and plan the reads of its frames ``wanted`` (``(k, frame)``: output
    position and frame); frames that are not stored are filled here. ``None``: nothing to read."""
    opened = open_committed(layout, shard)
    if opened is None:
        for k, _ in wanted:
            out[k] = layout.fill_value
        return None
    fd, path, st = opened
    try:
        index = shard_index(layout, fd, path, st)
        rows: dict[int, list[tuple[int, int]]] = {}
        first = shard * layout.shard_frames
        for k, frame in wanted:
            j, r = divmod(frame - first, layout.chunk_frames)
            rows.setdefault(j, []).append((r, k))
        chunks = []
        for j, chunk_rows in rows.items():
            span = index[j]
            if span is None:
                for _, k in chunk_rows:
                    out[k] = layout.fill_value
            else:
                chunks.append(_chunk(layout, span, chunk_rows, out))
    except BaseException:
        os.close(fd)
        raise
    if not chunks:
        os.close(fd)
        return None
    chunks.sort(key=lambda c: c.offset)
    return _Shard(fd, path, chunks)


def _chunk(layout: ShardLayout, span: tuple[int, int], rows: list[tuple[int, int]], out: np.ndarray) -> _Chunk:
    """Decode straight into the output where the chunk's rows are consecutive frames of it."""
    size = layout.chunk_frames
    r0, k0 = rows[0]
    base = k0 - r0
    if base >= 0 and base + size <= len(out) and rows[:size] == [(r, base + r) for r in range(size)]:
        return _Chunk(*span, out[base:base + size], rows[size:])
    return _Chunk(*span, np.empty(layout.chunk_shape, dtype=layout.dtype), rows)


# --- running ---------------------------------------------------------------------------------


def _run(layout: ShardLayout, shards: list[_Shard], out: np.ndarray) -> None:
    """Read every planned chunk: on this thread, or shared out among the read threads.

    The chunks are cut into :data:`UNITS_PER_THREAD` consecutive units per thread, which this
    thread and the pool's take in turn; a pool thread that the system does not schedule leaves
    its units to this one, so a busy machine reads as fast as one thread would.
    """
    work = [(s, c) for s in shards for c in s.chunks]
    total = sum(c.dest.nbytes for _, c in work)
    threads = read_threads()
    if threads <= 1 or len(work) <= 1 or sum(c.nbytes for _, c in work) < PARALLEL_MIN_BYTES:
        _read_share(layout, shards, out)
        return
    units = iter(_split(work, total, min(len(work), threads * UNITS_PER_THREAD)))
    lock = threading.Lock()

    def drain() -> None:
        while True:
            with lock:
                unit = next(units, None)
            if unit is None:
                return
            _read_share(layout, unit, out)

    pool = _executor(threads - 1)
    futures: list[Future[None]] = [pool.submit(drain) for _ in range(threads - 1)]
    try:
        drain()
    finally:
        started = [f for f in futures if not f.cancel()]
        wait_all(started)  # the shard files stay open until every unit is done with them
    for future in started:
        future.result()


def _split(work: list[tuple[_Shard, _Chunk]], total: int, parts: int) -> list[list[_Shard]]:
    """``work`` cut into ``parts`` consecutive shares of about equal output bytes."""
    shares: list[list[_Shard]] = [[] for _ in range(parts)]
    done = 0
    for shard, chunk in work:
        share = shares[min(parts - 1, done * parts // total)]
        if not share or share[-1].fd != shard.fd:
            share.append(_Shard(shard.fd, shard.path, []))
        share[-1].chunks.append(chunk)
        done += chunk.dest.nbytes
    return [share for share in shares if share]


def _read_share(layout: ShardLayout, shards: list[_Shard], out: np.ndarray) -> None:
    for shard in shards:
        for group in _read_groups(shard.chunks):
            _read_group(layout, shard, group, out)


def _read_groups(chunks: list[_Chunk]) -> list[list[_Chunk]]:
    """Chunks (in file order) that one read takes: all of them when they are close together."""
    lo, hi = chunks[0].offset, max(c.offset + c.nbytes for c in chunks)
    in_order = all(a.offset + a.nbytes <= b.offset for a, b in itertools.pairwise(chunks))
    if in_order and hi - lo <= 2 * sum(c.nbytes for c in chunks):
        return [chunks]
    return [[c] for c in chunks]


def _read_group(layout: ShardLayout, shard: _Shard, chunks: list[_Chunk], out: np.ndarray) -> None:
    """Read chunks that lie in file order with one ``preadv``, then check and decode each."""
    codec = layout.codec
    plain = [codec.plain_parts(c.nbytes, c.dest) for c in chunks]
    pos = chunks[0].offset
    scratch_nbytes = 0
    for c, parts in zip(chunks, plain, strict=True):
        scratch_nbytes += c.offset - pos + (c.nbytes if parts is None else 0)
        pos = c.offset + c.nbytes
    scratch, used = _buffer(scratch_nbytes), 0
    buffers: list[memoryview | bytearray] = []
    raw: list[memoryview | None] = []
    pos = chunks[0].offset
    for c, parts in zip(chunks, plain, strict=True):
        if c.offset > pos:
            buffers.append(scratch[used:used + c.offset - pos])
            used += c.offset - pos
        if parts is None:
            view = scratch[used:used + c.nbytes]
            raw.append(view)
            buffers.append(view)
            used += c.nbytes
        else:
            raw.append(None)
            buffers.extend(b for b in (parts[0], c.dest.data.cast("B"), parts[1]) if len(b))
        pos = c.offset + c.nbytes
    _preadv_all(shard.fd, shard.path, buffers, chunks[0].offset)
    for c, parts, data in zip(chunks, plain, raw, strict=True):
        if parts is not None:
            data = _check_plain(layout, shard.path, c.nbytes, c.dest, parts)
        if data is not None:
            decode_chunk(layout, shard.path, data, c.dest)
        for r, k in c.copies:
            out[k] = c.dest[r]


def _check_plain(
    layout: ShardLayout, path: str, nbytes: int, dest: np.ndarray, parts: tuple[bytearray, bytearray]
) -> memoryview | None:
    """``None`` when the chunk of ``nbytes`` read into ``dest`` was a plain copy (checked); else its
    stored bytes."""
    header, crc = parts
    try:
        if layout.codec.check_plain(header, crc, nbytes, dest):
            return None
    except ValueError as exc:
        raise corrupt(path, f"a chunk does not decode ({exc})") from None
    return memoryview(bytes(header) + dest.tobytes() + bytes(crc))


def _preadv_all(fd: int, path: str, buffers: list[memoryview | bytearray], offset: int) -> None:
    """Fill ``buffers`` from the file at ``offset`` (several calls where a call reads less)."""
    views = [memoryview(b).cast("B") for b in buffers]
    while views:
        got = os.preadv(fd, views[:_IOV_MAX], offset)
        if got <= 0:
            raise corrupt(path, "it ends before its last chunk")
        offset += got
        while views and got >= len(views[0]):
            got -= len(views[0])
            views.pop(0)
        if got:
            views[0] = views[0][got:]


def _buffer(nbytes: int) -> memoryview:
    """This thread's scratch buffer, at least ``nbytes`` long."""
    buf: bytearray | None = getattr(_scratch, "buf", None)
    if buf is None or len(buf) < nbytes:
        buf = bytearray(max(nbytes, 1 << 16))
        _scratch.buf = buf
    return memoryview(buf)[:nbytes]
