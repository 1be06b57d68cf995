"""Direct reads and writes of Zarr v3 shards on a local file system.

zarr-python spends most of a single-frame read in its generic machinery (async tasks, index
decoding, selection bookkeeping), not in I/O or decompression. For the one layout that uwlpd
writes, a frame is one inner chunk of one shard file, so it can be read with a few system
calls: open the shard, read its index (cached), ``pread`` the chunk and decode it straight
into the output array (:mod:`uwlpd.store.zarr_reads` plans and runs such reads, many chunks in
parallel; :func:`decode_chunk` here decodes one). The same module encodes whole shards, so writers can produce shard
files in parallel without zarr's per-chunk overhead.

Everything here reads and writes standard Zarr v3: the ``sharding_indexed`` codec with its
index at the end of the shard (``bytes`` + ``crc32c``), inner codecs ``bytes``, optionally one
``blosc`` or ``zstd`` codec and optionally ``crc32c`` (:mod:`uwlpd.store.zarr_chunks`). Any
other array (other codecs, remote stores, chunks that split a frame) makes
:func:`shard_layout` return ``None`` and callers use zarr itself.

Shard file layout (little-endian)::

    chunk bytes ... | index: uint64 (offset, nbytes) per inner chunk, C order | crc32c (4 B)

An inner chunk that was never written has offset and nbytes ``2**64 - 1`` and reads as the
fill value; a missing shard file reads as all fill value.
"""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import crc32c
import numpy as np
import zarr
from zarr.codecs import (
    Crc32cCodec,
    ShardingCodec,
    ShardingCodecIndexLocation,
)
from zarr.storage import LocalStore

from uwlpd.errors import CorruptDataError
from uwlpd.store.checksum import buffers_checksum, fd_checksum
from uwlpd.store.zarr_chunks import CRC_NBYTES, StoredChunks, little_bytes, stored_chunks

EMPTY = 2**64 - 1
"""Offset and length of an inner chunk that is not stored."""

INDEX_CACHE_SIZE = 4096
"""Parsed shard indexes kept per process (one entry is a few hundred bytes)."""

_IOV_MAX = 1024


@dataclass(frozen=True)
class ShardLayout:
    """Where and how the frames of one local sharded Zarr v3 array are stored.

    Axis 0 is the frame axis; a shard holds ``shard_frames`` frames, an inner chunk
    ``chunk_frames`` frames and the whole extent of every other axis.

    Attributes:
        directory: the array's directory (holds ``zarr.json``).
        shape: array shape.
        dtype: array dtype (native little-endian or single-byte).
        fill_value: 0-d array of ``dtype``; what unwritten chunks read as.
        shard_frames: frames per shard.
        chunk_frames: frames per inner chunk.
        codec: how one inner chunk is stored (compressor, checksum).
        chunk_key: shard number -> key of its file relative to ``directory`` (``c/3/0/0``).
        committed: shard number -> ``(size, checksum)`` of its file as the trial's commit record
            lists it (empty: no record). A listed shard that is missing, or whose size or
            checksum differ, is damaged; the checksum is checked once per file version and process.
    """

    directory: str
    shape: tuple[int, ...]
    dtype: np.dtype[Any]
    fill_value: np.ndarray
    shard_frames: int
    chunk_frames: int
    codec: StoredChunks
    chunk_key: Callable[[int], str]
    committed: Mapping[int, tuple[int, int]] = field(default_factory=dict, compare=False)
    _paths: dict[int, str] = field(default_factory=dict, init=False, compare=False, repr=False)

    @property
    def chunk_shape(self) -> tuple[int, ...]:
        """Shape of one inner chunk."""
        return (self.chunk_frames, *self.shape[1:])

    @property
    def chunks_per_shard(self) -> int:
        """Inner chunks per shard (along the frame axis; one along every other)."""
        return self.shard_frames // self.chunk_frames

    @property
    def index_nbytes(self) -> int:
        """Size of a shard's index including its crc32c."""
        return 16 * self.chunks_per_shard + CRC_NBYTES

    @property
    def num_shards(self) -> int:
        """Number of shards along the frame axis."""
        return -(-self.shape[0] // self.shard_frames)

    def shard_path(self, shard: int) -> str:
        """File of shard number ``shard``."""
        path = self._paths.get(shard)
        if path is None:
            path = self._paths[shard] = os.path.join(self.directory, self.chunk_key(shard))
        return path


def shard_layout(array: zarr.Array[Any]) -> ShardLayout | None:
    """The :class:`ShardLayout` of ``array``, or ``None`` when the direct path does not apply.

    It applies to a Zarr v3 array in a :class:`~zarr.storage.LocalStore` whose only codec is
    ``sharding_indexed`` with the index at the end (``bytes`` little-endian + ``crc32c``),
    inner codecs ``bytes`` (+ one ``blosc`` or ``zstd``), a numeric dtype, and chunks and shards
    that span every axis but the first.
    """
    meta = array.metadata
    store = array.store
    if meta.zarr_format != 3 or not isinstance(store, LocalStore) or len(meta.codecs) != 1:
        return None
    sharding = meta.codecs[0]
    dtype = np.dtype(array.dtype)
    if not isinstance(sharding, ShardingCodec) or not _plain_dtype(dtype):
        return None
    shard_shape = tuple(getattr(meta.chunk_grid, "chunk_shape", ()))
    chunk_shape = tuple(sharding.chunk_shape)
    shape = tuple(array.shape)
    if not shape or len(shard_shape) != len(shape) or len(chunk_shape) != len(shape):
        return None
    if shard_shape[1:] != shape[1:] or chunk_shape[1:] != shape[1:] or shard_shape[0] % chunk_shape[0]:
        return None
    if sharding.index_location != ShardingCodecIndexLocation.end or not _plain_index(sharding):
        return None
    codec = stored_chunks(sharding.codecs, dtype)
    if codec is None:
        return None
    encoding = meta.chunk_key_encoding
    zeros = (0,) * (len(shape) - 1)
    return ShardLayout(
        directory=os.path.abspath(os.path.join(str(store.root), array.path)),
        shape=shape,
        dtype=dtype,
        fill_value=np.array(meta.fill_value, dtype=dtype),
        shard_frames=int(shard_shape[0]),
        chunk_frames=int(chunk_shape[0]),
        codec=codec,
        chunk_key=lambda shard: encoding.encode_chunk_key((shard, *zeros)),
    )


def _plain_dtype(dtype: np.dtype[Any]) -> bool:
    native = dtype.itemsize == 1 or dtype.byteorder in ("<", "=" if sys.byteorder == "little" else "<")
    return dtype.kind in "biufc" and native and not dtype.fields and not dtype.subdtype


def _plain_index(sharding: ShardingCodec) -> bool:
    index = sharding.index_codecs
    return len(index) == 2 and little_bytes(index[0]) and isinstance(index[1], Crc32cCodec)


# --- reading -------------------------------------------------------------------------------

_index_cache: dict[tuple[str, int, int, int], list[tuple[int, int] | None]] = {}
_index_lock = threading.Lock()
_verified: set[tuple[str, int, int, int]] = set()
VERIFIED_CACHE_SIZE = 1 << 20
"""Shard file versions whose crc32c was checked against a commit record, kept per process."""


def clear_index_cache() -> None:
    """Forget every cached shard index."""
    with _index_lock:
        _index_cache.clear()
        _verified.clear()


def open_committed(layout: ShardLayout, shard: int) -> tuple[int, str, os.stat_result] | None:
    """Open shard file ``shard`` for reading, checked against the commit record.

    Returns:
        ``(fd, path, stat)`` (the caller closes ``fd``; ``stat`` is its ``os.fstat``), or ``None``
        when there is no file and the record lists none (the shard holds only the fill value).

    Raises:
        CorruptDataError: the file is missing though the trial was committed with it, or it differs
            from the record.
    """
    path = layout.shard_path(shard)
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        if shard in layout.committed:
            raise corrupt(path, "the file is missing, but the trial was committed with it") from None
        return None
    try:
        st = os.fstat(fd)
        verify_committed(layout, shard, fd, path, st)
    except BaseException:
        os.close(fd)
        raise
    return fd, path, st


def verify_committed(layout: ShardLayout, shard: int, fd: int, path: str, st: os.stat_result) -> None:
    """Check an open shard file (``st``: its ``os.fstat``) against the commit record (size always;
    checksum once per version).

    Raises:
        CorruptDataError: the file differs from the one the trial was committed with.
    """
    entry = layout.committed.get(shard)
    if entry is None:
        return
    size, crc = entry
    if st.st_size != size:
        raise corrupt(path, f"it has {st.st_size} bytes, but the trial was committed with {size} (truncated or "
                             "replaced)")
    key = (path, st.st_ino, st.st_mtime_ns, st.st_size)
    if key in _verified:
        return
    computed = fd_checksum(fd, size)
    if computed != crc:
        raise corrupt(path, f"its checksum {computed:08x} is not the {crc:08x} the trial was committed with "
                             "(replaced or damaged)")
    with _index_lock:
        if len(_verified) >= VERIFIED_CACHE_SIZE:
            _verified.clear()
        _verified.add(key)


def corrupt(path: str, what: str) -> CorruptDataError:
    """The error for a damaged shard file: ``what`` says how."""
    return CorruptDataError(f"shard {path} is damaged: {what}; re-write the trial or restore the file")


def shard_index(
    layout: ShardLayout, fd: int, path: str, st: os.stat_result | None = None
) -> list[tuple[int, int] | None]:
    """``(offset, nbytes)`` of each inner chunk of the open shard ``fd`` (``None``: not stored;
    ``st``: the file's ``os.fstat``, taken here if not given).

    Parsed indexes are cached by ``(path, inode, mtime_ns, size)``, so a replaced file is
    read afresh; the index's crc32c is checked whenever it is parsed.

    Raises:
        CorruptDataError: the file is too short, the checksum does not match, or an entry points
            outside the file.
    """
    st = os.fstat(fd) if st is None else st
    key = (path, st.st_ino, st.st_mtime_ns, st.st_size)
    cached = _index_cache.get(key)
    if cached is not None:
        return cached
    size = layout.index_nbytes
    data_end = st.st_size - size
    raw = os.pread(fd, size, data_end) if data_end >= 0 else b""
    if len(raw) != size:
        raise corrupt(path, f"{st.st_size} bytes cannot hold a {size}-byte shard index")
    stored_crc = int.from_bytes(raw[-CRC_NBYTES:], "little")
    if crc32c.crc32c(raw[:-CRC_NBYTES]) != stored_crc:
        raise corrupt(path, "the crc32c of its index does not match")
    pairs = np.frombuffer(raw, dtype="<u8", count=2 * layout.chunks_per_shard).reshape(-1, 2).tolist()
    entries: list[tuple[int, int] | None] = []
    for offset, nbytes in pairs:
        if offset == EMPTY and nbytes == EMPTY:
            entries.append(None)
        elif offset + nbytes > data_end:
            raise corrupt(path, f"a chunk at {offset}+{nbytes} lies outside its {data_end} data bytes")
        else:
            entries.append((offset, nbytes))
    with _index_lock:
        if len(_index_cache) >= INDEX_CACHE_SIZE:
            _index_cache.pop(next(iter(_index_cache)))
        _index_cache[key] = entries
    return entries


def decode_chunk(layout: ShardLayout, path: str, data: memoryview, out: np.ndarray) -> None:
    """Check and decode the stored bytes ``data`` of one inner chunk of the shard file ``path``
    into ``out`` (C-contiguous, the chunk's shape): every read of a compressed chunk comes here.

    The chunk's codec is ``layout.codec`` (:func:`~uwlpd.store.zarr_chunks.stored_chunks`
    chooses it from the array's metadata); it may be called from several threads at once.

    Raises:
        CorruptDataError: the checksum does not match, or the chunk does not decode to ``out``.
    """
    try:
        layout.codec.decode_into(data, out)
    except (ValueError, RuntimeError) as exc:
        raise corrupt(path, f"a chunk does not decode ({exc})") from None


# --- writing -------------------------------------------------------------------------------


def encode_shard(layout: ShardLayout, block: np.ndarray) -> list[Any]:
    """The bytes of one shard holding ``block``, as a list of buffers to write in order.

    Args:
        layout: the array's layout.
        block: the shard's frames, ``(n, *shape[1:])`` with ``1 <= n <= shard_frames``,
            C-contiguous, the layout's dtype. Fewer frames than a shard (the array's last
            shard) leave the chunks past them unstored; a partial chunk is padded with the
            fill value to full size, as zarr stores it.

    Returns:
        Chunk bytes in chunk order followed by the index and its crc32c.
    """
    index = np.full((layout.chunks_per_shard, 2), EMPTY, dtype="<u8")
    chunks = []
    for j in range(-(-len(block) // layout.chunk_frames)):
        chunk = block[j * layout.chunk_frames:(j + 1) * layout.chunk_frames]
        if len(chunk) < layout.chunk_frames:
            padded = np.empty(layout.chunk_shape, dtype=layout.dtype)
            padded[...] = layout.fill_value
            padded[:len(chunk)] = chunk
            chunk = padded
        chunks.append(np.ascontiguousarray(chunk))
    parts: list[Any] = []
    offset = 0
    for j, buffers in enumerate(layout.codec.encode(chunks)):
        nbytes = sum(memoryview(b).nbytes for b in buffers)
        index[j] = (offset, nbytes)
        parts.extend(buffers)
        offset += nbytes
    raw = index.tobytes()
    parts.append(raw + crc32c.crc32c(raw).to_bytes(CRC_NBYTES, "little"))
    return parts


def write_shard(layout: ShardLayout, shard: int, block: np.ndarray) -> tuple[int, int]:
    """Encode ``block`` (see :func:`encode_shard`) and write it as shard number ``shard``.

    The file is written in place: callers make it visible atomically by writing into a
    directory that is renamed into view when complete.

    Returns:
        ``(size, checksum)`` of the file written (:func:`uwlpd.store.commit.buffers_checksum`).
    """
    parts = encode_shard(layout, block)
    path = layout.shard_path(shard)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    views = [memoryview(p).cast("B") for p in parts]
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
    try:
        _write_all(fd, list(views))
    finally:
        os.close(fd)
    return buffers_checksum(views)


def copy_shard(source: ShardLayout, target: ShardLayout, shard: int) -> tuple[int, int] | None:
    """Copy shard number ``shard`` of ``source`` byte for byte into ``target`` (same shapes and codecs).

    The source file is checked against its commit record first. Returns ``(size, checksum)`` of the
    file written, or ``None`` when the source has no such file (all fill value).

    Raises:
        CorruptDataError: the source file differs from its commit record.
    """
    opened = open_committed(source, shard)
    if opened is None:
        return None
    fd, _, st = opened
    try:
        data = os.pread(fd, st.st_size, 0)
    finally:
        os.close(fd)
    out = target.shard_path(shard)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    with open(out, "wb") as fh:
        fh.write(data)
    return buffers_checksum([data])


def _write_all(fd: int, views: list[memoryview]) -> None:
    while views:
        written = os.writev(fd, views[:_IOV_MAX])
        while views and written >= len(views[0]):
            written -= len(views[0])
            views.pop(0)
        if written:
            views[0] = views[0][written:]
