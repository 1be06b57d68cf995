"""Zarr v3 backend: a local directory by default, any fsspec URL accepted.

Per-frame arrays are sharded: ``SHARD_FRAMES`` frames per shard file, one frame per inner
chunk, so a trial is a handful of files and a single frame is one small read. On a local file
system a group is written under a hidden ``.partial-*`` name and renamed into place on commit;
on an object store it is written in place and its ``complete`` attribute is set last.

On a local file system the hot paths bypass zarr-python (see :mod:`uwlpd.store.zarr_direct`):
frames are read straight from the shard files, and whole shards are encoded and written on a
pool of worker threads, one shard per task. The files are standard Zarr v3 either way.
Blosc runs single-threaded per call (``numcodecs.blosc.use_threads = False``, which zarr also
sets): its threaded mode serializes all callers behind one lock, while the pool keeps every
core busy with whole chunks. ``zarr.config`` is left as the user has it: zarr's own paths now
serve only small arrays, object stores and unusual keys, and no setting of
``threading.max_workers`` or ``async.concurrency`` tried changed zarr's per-chunk cost by
more than the noise (docs/benchmarks.md).
"""

from __future__ import annotations

import os
import shutil
import uuid
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import numcodecs
import numpy as np
import zarr
from zarr.codecs import BloscCodec, Crc32cCodec

from uwlpd.errors import CorruptDataError, DatasetExistsError, DatasetNotFoundError, ReadOnlyError, WriteError
from uwlpd.store import commit as records
from uwlpd.store.backend import ArrayHandle, Backend, GroupWriter, JSONDict, is_remote, local_path
from uwlpd.store.color_codecs import zarr_serializer
from uwlpd.store.layout import (
    COMMIT_ATTR,
    COMPLETE_ATTR,
    PARTIAL_PREFIX,
    TRASH_PREFIX,
    ArraySpec,
    Codec,
)
from uwlpd.store.remote import options_dict, url_to_fs
from uwlpd.store.zarr_array import ZarrArray
from uwlpd.store.zarr_direct import ShardLayout, copy_shard, shard_layout, write_shard

numcodecs.blosc.use_threads = False


def worker_count() -> int:
    """Threads used to encode shards: the CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


ZSTD_BLOCK_BYTES = 256 * 1024
"""Blosc block size for zstd. Blosc's own choice at level 1 is 32 KiB, where zstd spends much
of its time starting blocks: 256 KiB blocks encode 1.3-1.7x and decode 1.5x faster, and
compress depth 6.8x instead of 6.3x (thermal: 2.7x instead of 2.8x)."""


def zarr_compressor(codec: Codec) -> Any:
    """The zarr v3 codec for a layout :class:`Codec` (``None``: stored uncompressed)."""
    if codec.cname == "none":
        return None
    blocksize = ZSTD_BLOCK_BYTES if codec.cname == "zstd" else 0
    return BloscCodec(cname=codec.cname, clevel=codec.clevel, shuffle=codec.shuffle,  # type: ignore[arg-type]
                      blocksize=blocksize)


def _open_store(url: str, read_only: bool, storage_options: JSONDict | None = None) -> Any:
    if is_remote(url):
        store = zarr.storage.FsspecStore.from_url(url, storage_options=options_dict(storage_options),
                                                  read_only=read_only)
        store.fs.invalidate_cache()  # listings cached before other processes (workers) wrote
        return store
    return zarr.storage.LocalStore(local_path(url), read_only=read_only)


class ShardPool:
    """Runs shard writes on worker threads; the first error surfaces in :meth:`wait`.

    At most ``2 * workers`` writes are queued; :meth:`submit` waits for the oldest beyond
    that, so memory held by pending blocks stays bounded.
    """

    def __init__(self, workers: int) -> None:
        self._executor = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="uwlpd-shard")
        self._pending: deque[Future[None]] = deque()
        self._limit = 2 * workers

    def submit(self, task: Callable[[], None]) -> None:
        """Queue ``task``; raises the error of an earlier task if one failed."""
        while len(self._pending) >= self._limit:
            self._pending.popleft().result()
        self._pending.append(self._executor.submit(task))

    def wait(self) -> None:
        """Wait for every queued task; raise the first error among them."""
        error: BaseException | None = None
        while self._pending:
            future = self._pending.popleft()
            try:
                future.result()
            except BaseException as exc:
                error = error or exc
        if error is not None:
            raise error

    def shutdown(self) -> None:
        """Drop tasks that have not started, wait for running ones, and stop the threads."""
        for future in self._pending:
            future.cancel()
        self._pending.clear()
        self._executor.shutdown(wait=True, cancel_futures=True)


class ShardedArrayWriter:
    """What :meth:`ZarrGroupWriter.create_array` returns for a local sharded array.

    ``a[start:stop] = block`` with ``start`` on a shard boundary and ``stop`` at the next
    boundary (or the array's end) is encoded and written as one shard on the group's
    :class:`ShardPool`; ``block`` must stay unchanged until the group is committed. Any other
    assignment waits for the pool and goes through zarr.
    """

    def __init__(self, array: zarr.Array[Any], layout: ShardLayout, pool: ShardPool,
                 sums: dict[str, tuple[int, int]] | None = None, name: str = "") -> None:
        self._array = array
        self._layout = layout
        self._pool = pool
        self._sums = sums if sums is not None else {}
        self._name = name

    @property
    def shape(self) -> tuple[int, ...]:
        return self._layout.shape

    @property
    def dtype(self) -> np.dtype[Any]:
        return self._layout.dtype

    @property
    def zarr_array(self) -> zarr.Array[Any]:
        """The underlying zarr array."""
        return self._array

    def __setitem__(self, key: Any, value: Any) -> None:
        shard = self._whole_shard(key, value)
        if shard is None:
            self._pool.wait()
            for rel in [r for r in self._sums if r.startswith(f"{self._name}/")]:
                del self._sums[rel]  # zarr may rewrite shards written here: read them at commit
            self._array[key] = value
            return
        layout, block, sums, rel = self._layout, value, self._sums, f"{self._name}/{self._layout.chunk_key(shard)}"

        def task() -> None:
            result = write_shard(layout, shard, block)
            if isinstance(result, tuple):
                sums[rel] = result

        self._pool.submit(task)

    def copy_stored(self, source: Any) -> bool:
        """Copy ``source``'s shard files byte for byte when it is a local sharded array stored exactly as this
        one (same shape, dtype, chunks and codecs): a lossy color array converted with its own codec, which
        decoding and encoding again would degrade. Returns whether it did (the copies run on the pool)."""
        layout = getattr(source, "layout", None)
        if not isinstance(layout, ShardLayout) or not _same_storage(source.zarr_array, self._array):
            return False
        target, sums = self._layout, self._sums
        for shard in range(layout.num_shards):
            rel = f"{self._name}/{target.chunk_key(shard)}"

            def task(shard: int = shard, rel: str = rel) -> None:
                result = copy_shard(layout, target, shard)
                if result is not None:
                    sums[rel] = result

            self._pool.submit(task)
        return True

    def _whole_shard(self, key: Any, value: Any) -> int | None:
        if not isinstance(key, slice) or key.step not in (None, 1) or not isinstance(value, np.ndarray):
            return None
        n, frames = self._layout.shape[0], self._layout.shard_frames
        start, stop, _ = key.indices(n)
        whole = start % frames == 0 and stop == min(start + frames, n) and stop > start
        fits = value.shape == (stop - start, *self._layout.shape[1:]) and value.dtype == self._layout.dtype
        if not (whole and fits and value.flags.c_contiguous):
            return None
        return start // frames


class ZarrGroupWriter(GroupWriter):
    """Writes one group of a Zarr dataset; see the module docstring for visibility."""

    def __init__(self, backend: ZarrBackend, parent: str, name: str, overwrite: bool, *,
                 update: bool = False) -> None:
        self._backend = backend
        self._parent, self._name, self._overwrite = parent, name, overwrite or update
        self._final = f"{parent}/{name}"
        self._local = not is_remote(backend.url)
        self._pool: ShardPool | None = None
        self._entries: dict[str, dict[str, Any]] = {}
        self._sums: dict[str, tuple[int, int]] = {}
        if self._local:
            self._path = f"{parent}/{PARTIAL_PREFIX}{name}-{uuid.uuid4().hex[:12]}"
        else:
            if overwrite:
                backend.delete_group(self._final)
            self._path = self._final
        if update:
            self._stage_copy()
            self._group = zarr.open_group(backend.store, path=self._path, mode="r+", use_consolidated=False)
        else:
            self._group = zarr.open_group(
                backend.store, path=self._path, mode="w", attributes={COMPLETE_ATTR: False}
            )

    def _stage_copy(self) -> None:
        """Stage a copy of the committed group to update: its files hard-linked (no data copied;
        committed files are never written in place), its record's arrays and checksums kept."""
        record = self._backend.commit_record(self._final) or {}
        self._entries = dict(record.get("arrays") or {})
        source = os.path.join(self._backend.root_dir, self._final)
        target = os.path.join(self._backend.root_dir, self._path)
        try:
            for rel in records.group_files(source):
                os.makedirs(os.path.dirname(os.path.join(target, rel)), exist_ok=True)
                _link_or_copy(os.path.join(source, rel), os.path.join(target, rel))
            shutil.copyfile(os.path.join(source, "zarr.json"), os.path.join(target, "zarr.json"))
        except BaseException:
            shutil.rmtree(target, ignore_errors=True)
            raise
        self._sums = {rel: (int(v[0]), int(v[1])) for rel, v in (record.get("files") or {}).items()}

    def create_array(self, spec: ArraySpec, shape: tuple[int, ...], attrs: JSONDict) -> Any:
        if spec.name in self._entries:  # replacing an array of the group being updated
            if self._local:
                shutil.rmtree(os.path.join(self._backend.root_dir, self._path, spec.name), ignore_errors=True)
            del self._entries[spec.name]
            for rel in [r for r in self._sums if r.startswith(f"{spec.name}/")]:
                del self._sums[rel]
        image = spec.image_codec
        compressor = zarr_compressor(spec.codec) if image is None else None
        array = self._group.create_array(
            spec.name,
            shape=shape,
            dtype=spec.dtype,
            chunks=spec.chunk_shape(shape),
            shards=spec.shard_shape(shape),
            serializer="auto" if image is None else zarr_serializer(image),
            compressors=[c for c in (compressor, Crc32cCodec()) if c is not None],  # every chunk checksummed
            fill_value=0,
            attributes=attrs,
            dimension_names=list(spec.dimension_names()),
        )
        self._entries[spec.name] = records.array_entry(shape, spec.dtype, spec.codec) if image is None else \
            records.array_entry(shape, spec.dtype, Codec(image.kind, image.quality or 0, "noshuffle"),
                                color_codec=str(image))
        layout = shard_layout(array) if self._local and spec.per_frame else None
        if layout is None:
            return array
        if self._pool is None:
            self._pool = ShardPool(worker_count())
        return ShardedArrayWriter(array, layout, self._pool, self._sums, spec.name)

    def commit(self, attrs: JSONDict) -> None:
        if self._pool is not None:
            self._pool.wait()
            self._pool.shutdown()
            self._pool = None
        directory = os.path.join(self._backend.root_dir, self._path) if self._local else None
        record = records.make_record(attrs, self._entries, directory, self._sums)
        self._group.attrs.put({**attrs, COMPLETE_ATTR: True, COMMIT_ATTR: record})  # the commit record, last
        if self._local:
            self._move_into_place()

    def _move_into_place(self) -> None:
        root = self._backend.root_dir
        final = os.path.join(root, self._final)
        trash = None
        if os.path.exists(final):
            if not self._overwrite:
                raise WriteError(f"{final} appeared while it was being written; not replaced")
            trash = os.path.join(root, self._parent, f"{TRASH_PREFIX}{self._name}-{uuid.uuid4().hex[:8]}")
            os.rename(final, trash)
        os.rename(os.path.join(root, self._path), final)
        if trash is not None:
            shutil.rmtree(trash, ignore_errors=True)

    def abort(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
        self._backend.delete_group(self._path)


class ZarrBackend(Backend):
    """Format v1 on Zarr v3 (directory or object store)."""

    name = "zarr"

    def __init__(self, url: str, group: zarr.Group, read_only: bool,
                 storage_options: JSONDict | None = None) -> None:
        self.url = url
        self.read_only = read_only
        self.storage_options = options_dict(storage_options)
        self._root = group
        self.store = group.store

    @property
    def root_dir(self) -> str:
        """Local directory of the dataset (local stores only)."""
        return local_path(self.url)

    @classmethod
    def exists(cls, url: str, storage_options: JSONDict | None = None) -> bool:
        if is_remote(url):
            fs, path = url_to_fs(url, storage_options)
            return bool(fs.exists(path))
        return os.path.exists(local_path(url))

    @classmethod
    def create(cls, url: str, root_attrs: JSONDict, overwrite: bool = False,
               storage_options: JSONDict | None = None) -> ZarrBackend:
        if cls.exists(url, storage_options):
            if not overwrite:
                raise DatasetExistsError(f"{url} already exists (replacing it must be asked for)")
            if is_remote(url):
                fs, path = url_to_fs(url, storage_options)
                fs.rm(path, recursive=True)
            else:
                shutil.rmtree(local_path(url))
        group = zarr.open_group(_open_store(url, False, storage_options), mode="w-", attributes=root_attrs)
        return cls(url, group, read_only=False, storage_options=storage_options)

    @classmethod
    def open(cls, url: str, read_only: bool = True, storage_options: JSONDict | None = None) -> ZarrBackend:
        if not cls.exists(url, storage_options):
            raise DatasetNotFoundError(f"no dataset at {url}")
        try:
            group = zarr.open_group(
                _open_store(url, read_only, storage_options), mode="r" if read_only else "r+",
                use_consolidated=False,
            )
        except (FileNotFoundError, KeyError, ValueError, TypeError) as exc:
            from uwlpd.errors import NotADatasetError

            raise NotADatasetError(f"{url} is not a Zarr v3 group, so not a uwlpd dataset ({exc})") from None
        return cls(url, group, read_only=read_only, storage_options=storage_options)

    def _check_writable(self) -> None:
        if self.read_only:
            raise ReadOnlyError(f"{self.url} is open read-only; open it with mode='a' to write")

    def root_attrs(self) -> JSONDict:
        return dict(self._root.attrs)

    def set_root_attrs(self, attrs: JSONDict) -> None:
        self._check_writable()
        self._root.attrs.put(attrs)

    def metadata_location(self, path: str) -> str:
        """The file holding the group's metadata (for messages)."""
        return f"{self.url.rstrip('/')}/{path}/zarr.json"

    def _group(self, path: str) -> zarr.Group | None:
        """The group at ``path``; ``None`` if there is none (or an array is there).

        Raises:
            CorruptDataError: its ``zarr.json`` exists but cannot be read.
        """
        try:
            node = zarr.open_group(self.store, path=path, mode="r", use_consolidated=False)
        except (zarr.errors.NodeNotFoundError, zarr.errors.ContainsArrayError, FileNotFoundError):
            return None
        except Exception as exc:
            raise CorruptDataError(f"{self.metadata_location(path)} cannot be read ({type(exc).__name__}: {exc}); "
                                   "the file is damaged: restore it or re-write the group") from None
        return node

    def raw_group_attrs(self, path: str) -> JSONDict | None:
        node = self._group(path)
        return dict(node.attrs) if node is not None else None

    def children(self, group: str) -> list[str]:
        if not is_remote(self.url):
            directory = os.path.join(self.root_dir, group)
            if not os.path.isdir(directory):
                return []
            return sorted(
                name for name in os.listdir(directory)
                if os.path.isfile(os.path.join(directory, name, "zarr.json"))
            )
        node = self._group(group)
        return sorted(node.group_keys()) if node is not None else []

    def stray_children(self, group: str) -> list[str]:
        if is_remote(self.url):
            return []
        directory = os.path.join(self.root_dir, group)
        if not os.path.isdir(directory):
            return []
        return sorted(n for n in os.listdir(directory) if not n.startswith(".")
                      and os.path.isdir(os.path.join(directory, n))
                      and not os.path.isfile(os.path.join(directory, n, "zarr.json")))

    def check_group(self, path: str, deep: bool = False) -> list[str]:
        record = self.commit_record(path)
        if record is None or is_remote(self.url):
            return []
        return records.check_files(os.path.join(self.root_dir, path), record, path)

    def set_group_attrs(self, path: str, attrs: JSONDict) -> None:
        self._check_writable()
        node = zarr.open_group(self.store, path=path, mode="a", use_consolidated=False)
        node.attrs.put(attrs)

    def arrays(self, path: str) -> dict[str, ArrayHandle]:
        raw = self.raw_group_attrs(path)
        if raw is None:
            return {}
        if is_remote(self.url):
            node = self._group(path)
            assert node is not None
            try:
                members = list(node.members(max_depth=None))
            except Exception as exc:
                raise CorruptDataError(f"the arrays of {self.url}/{path} cannot be read ({exc})") from None
            return {name: ZarrArray(member) for name, member in members if isinstance(member, zarr.Array)}
        record = raw.get(COMMIT_ATTR) if isinstance(raw.get(COMMIT_ATTR), dict) else None
        found = {name: self._array(f"{path}/{name}", records.record_files(record, name))
                 for name in _array_dirs(os.path.join(self.root_dir, path))}
        return dict(sorted(found.items()))

    def _array(self, path: str, committed: dict[str, tuple[int, int]]) -> ZarrArray:
        try:
            array = zarr.open_array(self.store, path=path, mode="r", use_consolidated=False)
        except Exception as exc:
            raise CorruptDataError(f"{self.metadata_location(path)} cannot be read as a Zarr array "
                                   f"({type(exc).__name__}: {exc}); restore it or re-write the group") from None
        return ZarrArray(array, committed, os.path.join(self.root_dir, path))

    def begin_group(self, parent: str, name: str, overwrite: bool) -> GroupWriter:
        self._check_writable()
        return ZarrGroupWriter(self, parent, name, overwrite)

    def begin_update(self, parent: str, name: str) -> GroupWriter:
        """Local stores: a hard-linked staging copy of the group, renamed into place on commit
        (see :class:`ZarrGroupWriter`). Object stores cannot rename: ``NotImplementedError``."""
        self._check_writable()
        if is_remote(self.url):
            return super().begin_update(parent, name)
        return ZarrGroupWriter(self, parent, name, overwrite=True, update=True)

    def complete_children(self, group: str) -> list[str]:
        if is_remote(self.url):
            return super().complete_children(group)
        return [n for n in self.children(group) if not n.startswith(".")]  # only committed groups are renamed in

    def delete_group(self, path: str) -> None:
        self._check_writable()
        if is_remote(self.url):
            fs, root = url_to_fs(self.url, self.storage_options)
            target = f"{root.rstrip('/')}/{path}"
            if fs.exists(target):
                fs.rm(target, recursive=True)
        else:
            shutil.rmtree(os.path.join(self.root_dir, path), ignore_errors=True)


def _same_storage(a: zarr.Array[Any], b: zarr.Array[Any]) -> bool:
    """Whether two arrays store their chunks identically (shape, dtype, chunk grid and key, fill, codecs)."""
    keys = ("shape", "data_type", "chunk_grid", "chunk_key_encoding", "fill_value", "codecs")
    da, db = a.metadata.to_dict(), b.metadata.to_dict()
    return all(da.get(k) == db.get(k) for k in keys)


def _link_or_copy(source: str, target: str) -> None:
    try:
        os.link(source, target)
    except OSError:  # a file system without hard links
        shutil.copyfile(source, target)


def _array_dirs(directory: str) -> list[str]:
    """Paths (relative to ``directory``, ``/``-separated) of the Zarr arrays below a group directory."""
    import json

    out = []
    for root, dirs, files in os.walk(directory):
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") and d != "c")
        if root == directory or "zarr.json" not in files:
            continue
        meta = os.path.join(root, "zarr.json")
        try:
            with open(meta, "rb") as fh:
                node_type = json.loads(fh.read()).get("node_type")
        except (OSError, ValueError, AttributeError) as exc:
            raise CorruptDataError(f"{meta} cannot be read ({type(exc).__name__}: {exc}); the file is damaged: "
                                   "restore it or re-write the group") from None
        if node_type == "array":
            out.append(os.path.relpath(root, directory).replace(os.sep, "/"))
            dirs[:] = []
    return out
