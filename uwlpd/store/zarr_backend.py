"""Zarr v3 backend: a local directory by default, any fsspec URL accepted.

Per-frame arrays are sharded: ``SHARD_FRAMES`` frames per shard file, one frame per inner
chunk, so a trial is a handful of files and a single frame is one small read. On a local file
system a group is written under a hidden ``.partial-*`` name and renamed into place on commit;
on an object store it is written in place and its ``complete`` attribute is set last.
"""

from __future__ import annotations

import os
import shutil
import uuid
from typing import Any

import numpy as np
import zarr
from zarr.codecs import BloscCodec

from uwlpd.errors import DatasetExistsError, DatasetNotFoundError, ReadOnlyError, WriteError
from uwlpd.store.backend import ArrayHandle, Backend, GroupWriter, JSONDict, is_remote, local_path
from uwlpd.store.layout import (
    COMPLETE_ATTR,
    PARTIAL_PREFIX,
    TRASH_PREFIX,
    ArraySpec,
    Codec,
)

_DIM_NAMES = {"T": "frame", "H": "y", "W": "x", "h": "y", "w": "x", "N": "point", 3: "channel", 2: "xy"}


def zarr_compressor(codec: Codec) -> Any:
    """The zarr v3 codec for a layout :class:`Codec`."""
    if codec.cname == "none":
        return None
    return BloscCodec(cname=codec.cname, clevel=codec.clevel, shuffle=codec.shuffle)


def _open_store(url: str, read_only: bool) -> Any:
    if is_remote(url):
        return zarr.storage.FsspecStore.from_url(url, read_only=read_only)
    return zarr.storage.LocalStore(local_path(url), read_only=read_only)


class ZarrArray:
    """An :class:`ArrayHandle` over a zarr array."""

    def __init__(self, array: zarr.Array) -> None:
        self._array = array

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(self._array.shape)

    @property
    def dtype(self) -> np.dtype[Any]:
        return np.dtype(self._array.dtype)

    @property
    def attrs(self) -> JSONDict:
        return dict(self._array.attrs)

    @property
    def zarr_array(self) -> zarr.Array:
        """The underlying zarr array."""
        return self._array

    def __getitem__(self, key: Any) -> np.ndarray:
        return np.asarray(self._array[key])


class ZarrGroupWriter(GroupWriter):
    """Writes one group of a Zarr dataset; see the module docstring for visibility."""

    def __init__(self, backend: ZarrBackend, parent: str, name: str, overwrite: bool) -> None:
        self._backend = backend
        self._parent, self._name, self._overwrite = parent, name, overwrite
        self._final = f"{parent}/{name}"
        self._local = not is_remote(backend.url)
        if self._local:
            self._path = f"{parent}/{PARTIAL_PREFIX}{name}-{uuid.uuid4().hex[:12]}"
        else:
            if overwrite:
                backend.delete_group(self._final)
            self._path = self._final
        self._group = zarr.open_group(
            backend.store, path=self._path, mode="w", attributes={COMPLETE_ATTR: False}
        )

    def create_array(self, spec: ArraySpec, shape: tuple[int, ...], attrs: JSONDict) -> Any:
        dims = [_DIM_NAMES.get(d, str(d)) for d in spec.dims]
        compressor = zarr_compressor(spec.codec)
        return self._group.create_array(
            spec.name,
            shape=shape,
            dtype=spec.dtype,
            chunks=spec.chunk_shape(shape),
            shards=spec.shard_shape(shape),
            compressors=[compressor] if compressor is not None else None,
            fill_value=0,
            attributes=attrs,
            dimension_names=dims,
        )

    def commit(self, attrs: JSONDict) -> None:
        self._group.attrs.put({**attrs, COMPLETE_ATTR: True})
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
        self._backend.delete_group(self._path)


class ZarrBackend(Backend):
    """Format v1 on Zarr v3 (directory or object store)."""

    name = "zarr"

    def __init__(self, url: str, group: zarr.Group, read_only: bool) -> None:
        self.url = url
        self.read_only = read_only
        self._root = group
        self.store = group.store

    @property
    def root_dir(self) -> str:
        """Local directory of the dataset (local stores only)."""
        return local_path(self.url)

    @classmethod
    def exists(cls, url: str) -> bool:
        if is_remote(url):
            import fsspec

            fs, path = fsspec.core.url_to_fs(url)
            return bool(fs.exists(path))
        return os.path.exists(local_path(url))

    @classmethod
    def create(cls, url: str, root_attrs: JSONDict, overwrite: bool = False) -> ZarrBackend:
        if cls.exists(url):
            if not overwrite:
                raise DatasetExistsError(f"{url} already exists; pass overwrite to replace it")
            if is_remote(url):
                import fsspec

                fs, path = fsspec.core.url_to_fs(url)
                fs.rm(path, recursive=True)
            else:
                shutil.rmtree(local_path(url))
        group = zarr.open_group(_open_store(url, read_only=False), mode="w-", attributes=root_attrs)
        return cls(url, group, read_only=False)

    @classmethod
    def open(cls, url: str, read_only: bool = True) -> ZarrBackend:
        if not cls.exists(url):
            raise DatasetNotFoundError(f"no dataset at {url}")
        try:
            group = zarr.open_group(
                _open_store(url, read_only=read_only), mode="r" if read_only else "r+",
                use_consolidated=False,
            )
        except (FileNotFoundError, KeyError, ValueError, TypeError) as exc:
            from uwlpd.errors import NotADatasetError

            raise NotADatasetError(f"{url} is not a Zarr v3 group, so not a uwlpd dataset ({exc})") from None
        return cls(url, group, read_only=read_only)

    def _check_writable(self) -> None:
        if self.read_only:
            raise ReadOnlyError(f"{self.url} is open read-only; open it with mode='a' to write")

    def root_attrs(self) -> JSONDict:
        return dict(self._root.attrs)

    def set_root_attrs(self, attrs: JSONDict) -> None:
        self._check_writable()
        self._root.attrs.put(attrs)

    def _group(self, path: str) -> zarr.Group | None:
        try:
            node = zarr.open_group(self.store, path=path, mode="r", use_consolidated=False)
        except (FileNotFoundError, KeyError, ValueError, TypeError):
            return None
        return node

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

    def group_attrs(self, path: str) -> JSONDict | None:
        node = self._group(path)
        return dict(node.attrs) if node is not None else None

    def set_group_attrs(self, path: str, attrs: JSONDict) -> None:
        self._check_writable()
        node = zarr.open_group(self.store, path=path, mode="a", use_consolidated=False)
        node.attrs.put(attrs)

    def arrays(self, path: str) -> dict[str, ArrayHandle]:
        node = self._group(path)
        if node is None:
            return {}
        return {
            name: ZarrArray(member)
            for name, member in node.members(max_depth=None)
            if isinstance(member, zarr.Array)
        }

    def begin_group(self, parent: str, name: str, overwrite: bool) -> GroupWriter:
        self._check_writable()
        return ZarrGroupWriter(self, parent, name, overwrite)

    def delete_group(self, path: str) -> None:
        self._check_writable()
        if is_remote(self.url):
            import fsspec

            fs, root = fsspec.core.url_to_fs(self.url)
            target = f"{root.rstrip('/')}/{path}"
            if fs.exists(target):
                fs.rm(target, recursive=True)
        else:
            shutil.rmtree(os.path.join(self.root_dir, path), ignore_errors=True)
