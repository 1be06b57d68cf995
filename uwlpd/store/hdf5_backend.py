"""HDF5 backend: the whole dataset in one file.

A writing session works on a temporary copy (``<file>.partial-<hex>``) that replaces the file
only on :meth:`Hdf5Backend.commit`; an aborted or crashed session leaves the original file
untouched. Attributes hold the same JSON values as in Zarr: strings, numbers and booleans are
stored natively, lists and mappings as JSON text, and the names of the JSON-encoded attributes
are listed in the ``uwlpd_json_attrs`` attribute of the same object.

Compression uses only filters built into every HDF5 library (shuffle + deflate), so plain
``h5py`` (or any HDF5 tool) reads the file without uwlpd or plugins.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from typing import Any

import h5py
import numpy as np

from uwlpd.errors import (
    ColorCodecError,
    CorruptDataError,
    DatasetExistsError,
    DatasetNotFoundError,
    NotADatasetError,
    ReadOnlyError,
)
from uwlpd.store import commit as records
from uwlpd.store.backend import ArrayHandle, Backend, GroupWriter, JSONDict, local_path
from uwlpd.store.layout import COMMIT_ATTR, COMPLETE_ATTR, PARTIAL_PREFIX, ArraySpec, Codec

JSON_ATTRS = "uwlpd_json_attrs"
LIBVER = ("v108", "latest")
"""Lowest HDF5 file format that stores attributes larger than 64 KiB (the catalog)."""


SCALE_NOTE = "This is a netCDF dimension but not a netCDF variable."
"""The ``NAME`` of a dimension scale that is only a dimension (netCDF-4), followed by its size."""


SCALE_ATTRS = frozenset({"DIMENSION_LIST", "REFERENCE_LIST", "CLASS", "NAME", "DIMENSION_LABELS", "_Netcdf4Dimid"})
"""Attributes HDF5 dimension scales keep on the arrays and scales (no metadata of the dataset)."""


def attach_scales(group: h5py.Group, dataset: h5py.Dataset, names: tuple[str, ...]) -> None:
    """Name the axes of ``dataset`` by dimension scales of ``group`` (format 1.4), made on first use.

    netCDF-4 readers (h5netcdf, netCDF4, xarray) then see named dimensions instead of
    ``phony_dim_*``. A name already used for an axis of another size leaves that axis unnamed.
    """
    for axis, (name, size) in enumerate(zip(names, dataset.shape, strict=True)):
        scale = group.get(name)
        if scale is None:
            scale = group.create_dataset(name, shape=(size,), dtype=np.float32)
            scale.make_scale(f"{SCALE_NOTE}{size:10d}")
        if isinstance(scale, h5py.Dataset) and h5py.h5ds.is_scale(scale.id) and scale.shape == (size,):
            dataset.dims[axis].attach_scale(scale)


def _detach_scales(dataset: h5py.Dataset) -> None:
    for dim in dataset.dims:
        for scale in list(dim.values()):
            dim.detach_scale(scale)


def is_scale(obj: Any) -> bool:
    """Whether ``obj`` is a dimension scale (which names axes and is no array of the dataset)."""
    return isinstance(obj, h5py.Dataset) and bool(h5py.h5ds.is_scale(obj.id))


def encode_attrs(obj: h5py.HLObject, attrs: JSONDict) -> None:
    """Replace the attributes of ``obj`` with ``attrs`` (see the module docstring)."""
    obj.attrs.clear()
    encoded: list[str] = []
    for key, value in attrs.items():
        if isinstance(value, (dict, list)) or value is None:
            obj.attrs[key] = json.dumps(value)
            encoded.append(key)
        else:
            obj.attrs[key] = value
    if encoded:
        obj.attrs[JSON_ATTRS] = json.dumps(encoded)


def decode_attrs(obj: h5py.HLObject) -> JSONDict:
    """The attributes of ``obj`` as the JSON values they were written from.

    Raises:
        CorruptDataError: an attribute cannot be read or is not the JSON it should be.
    """
    try:
        raw = {key: obj.attrs[key] for key in obj.attrs if key not in SCALE_ATTRS}
    except (OSError, KeyError, ValueError, TypeError) as exc:
        raise _bad_attr(obj, "", exc) from None
    encoded = set(_json(obj, JSON_ATTRS, raw.pop(JSON_ATTRS))) if JSON_ATTRS in raw else set()
    out: JSONDict = {}
    for key, value in raw.items():
        if key in encoded:
            out[key] = _json(obj, key, value)
        elif isinstance(value, bytes):
            out[key] = value.decode()
        elif isinstance(value, np.generic):
            out[key] = value.item()
        else:
            out[key] = value
    return out


def _json(obj: h5py.HLObject, key: str, value: Any) -> Any:
    try:
        return json.loads(value)
    except (ValueError, TypeError) as exc:
        raise _bad_attr(obj, key, exc) from None


def _bad_attr(obj: h5py.HLObject, key: str, exc: Exception) -> CorruptDataError:
    what = f"attribute {key!r} of {obj.name}" if key else f"the attributes of {obj.name}"
    return CorruptDataError(f"{obj.file.filename}: {what} cannot be read ({type(exc).__name__}: {exc}); the file "
                            "is damaged: restore it or re-write the group")


def hdf5_color_codec_error(codec: str, where: str) -> ColorCodecError:
    """HDF5 stores color losslessly only: JPEG or JPEG XL as an HDF5 filter would need a plugin
    that plain h5py lacks, so such a file would not be readable by h5py alone (docs/format.md)."""
    return ColorCodecError(f"{where}: HDF5 datasets store color losslessly only (--color-codec lossless), not "
                           f"{codec}: a JPEG or JPEG XL filter would need an HDF5 plugin that plain h5py lacks. "
                           "Write a Zarr dataset (a .zarr output) for compact color")


def hdf5_filters(codec: Codec, dtype: np.dtype[Any]) -> dict[str, Any]:
    """``create_dataset`` keyword arguments for a layout :class:`Codec` (built-in filters only).

    HDF5 has no lz4 built in, so :data:`~uwlpd.store.layout.FAST` (color) is stored
    uncompressed: deflate makes JPEG-decoded camera color ~2x smaller but writes it ~16x and
    reads a frame ~13x slower (``tools/bench_store.py``, docs/benchmarks.md). Every other codec
    becomes deflate level 1, after byte shuffle for multi-byte types where the codec shuffles;
    level 3 makes depth 7.4x instead of 6.1x smaller at 0.7x the speed, level 6 9x at 0.3x.
    Every chunk carries a checksum, so damaged bytes are an error on read: deflate's own adler32,
    and the built-in Fletcher-32 filter where a chunk is stored uncompressed.
    """
    from uwlpd.store.layout import FAST

    if codec.cname == "none" or codec == FAST:
        return {"fletcher32": True}
    shuffle = codec.shuffle != "noshuffle" and dtype.itemsize > 1
    return {"compression": "gzip", "compression_opts": 1, "shuffle": shuffle}


class Hdf5Array:
    """An :class:`ArrayHandle` over an h5py dataset."""

    def __init__(self, dataset: h5py.Dataset) -> None:
        self._dataset = dataset

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(self._dataset.shape)

    @property
    def dtype(self) -> np.dtype[Any]:
        dtype: np.dtype[Any] = np.dtype(self._dataset.dtype)
        return dtype

    @property
    def attrs(self) -> JSONDict:
        return decode_attrs(self._dataset)

    def __getitem__(self, key: Any) -> np.ndarray:
        try:
            return np.asarray(self._dataset[key])
        except OSError as exc:  # a chunk whose filter fails: damaged bytes
            raise CorruptDataError(
                f"{self._dataset.file.filename}: {self._dataset.name} cannot be read ({exc}); the file is damaged, "
                "restore it or re-write the trial"
            ) from None


class Hdf5GroupWriter(GroupWriter):
    """Writes one group inside the session's temporary file."""

    def __init__(self, file: h5py.File, parent: str, name: str, overwrite: bool, scales: bool = True) -> None:
        self._file = file
        self._scales = scales
        self._codecs: dict[str, Codec] = {}
        self._names: dict[str, tuple[str, ...]] = {}
        self._final = f"{parent}/{name}"
        self._overwrite = overwrite
        self._path = f"{parent}/{PARTIAL_PREFIX}{name}-{uuid.uuid4().hex[:12]}"
        self._group = file.require_group(self._path)

    def create_array(self, spec: ArraySpec, shape: tuple[int, ...], attrs: JSONDict) -> Any:
        if spec.image_codec is not None:
            raise hdf5_color_codec_error(str(spec.image_codec), self._file.filename)
        if 0 in shape:  # HDF5 cannot chunk an empty array; store it contiguous
            dataset = self._group.create_dataset(spec.name, shape=shape, dtype=spec.dtype)
        else:
            dataset = self._group.create_dataset(
                spec.name, shape=shape, dtype=spec.dtype, chunks=spec.chunk_shape(shape),
                fillvalue=0, **hdf5_filters(spec.codec, spec.dtype),
            )
        encode_attrs(dataset, attrs)
        if self._scales:
            attach_scales(self._group, dataset, spec.dimension_names())
        self._codecs[spec.name] = spec.codec
        self._names[spec.name] = spec.dimension_names()
        return dataset

    @property
    def names(self) -> dict[str, tuple[str, ...]]:
        """The dimension names of each array created so far, by name."""
        return dict(self._names)

    @property
    def path(self) -> str:
        """The staging group's path in the file."""
        return self._path

    @property
    def codecs(self) -> dict[str, Codec]:
        """The codec of each array created so far, by name."""
        return dict(self._codecs)

    def commit(self, attrs: JSONDict) -> None:
        entries = {}
        for name, codec in self._codecs.items():
            dataset = self._group[name]
            entries[name] = records.array_entry(dataset.shape, dataset.dtype, codec, **_storage(dataset))
        record = records.make_record(attrs, entries)
        encode_attrs(self._group, {**attrs, COMPLETE_ATTR: True, COMMIT_ATTR: record})
        if self._final in self._file:
            del self._file[self._final]
        self._file.move(self._path, self._final)

    def abort(self) -> None:
        if self._path in self._file:
            del self._file[self._path]


class Hdf5GroupUpdater(GroupWriter):
    """Adds or replaces arrays of a committed group inside the session's temporary file.

    New arrays are written into a staging group and moved into the group on commit, with the
    group's record rewritten to list them; the session's file replaces the dataset only on
    :meth:`Hdf5Backend.commit`, so a crash at any point leaves the dataset as it was.
    """

    def __init__(self, file: h5py.File, parent: str, name: str) -> None:
        self._file = file
        self._final = f"{parent}/{name}"
        self._stage = Hdf5GroupWriter(file, parent, name, overwrite=True, scales=False)

    def create_array(self, spec: ArraySpec, shape: tuple[int, ...], attrs: JSONDict) -> Any:
        return self._stage.create_array(spec, shape, attrs)

    def commit(self, attrs: JSONDict) -> None:
        group = self._file[self._final]
        record = decode_attrs(group).get(COMMIT_ATTR)
        entries = dict(record.get("arrays") or {}) if isinstance(record, dict) else {}
        for name, codec in self._stage.codecs.items():
            if name in group:
                _detach_scales(group[name])
                del group[name]
            parent = name.rsplit("/", 1)[0] if "/" in name else ""
            if parent:
                group.require_group(parent)
            self._file.move(f"{self._stage.path}/{name}", f"{self._final}/{name}")
            dataset = group[name]
            attach_scales(group, dataset, self._stage.names[name])
            entries[name] = records.array_entry(dataset.shape, dataset.dtype, codec, **_storage(dataset))
        self._stage.abort()
        encode_attrs(group, {**attrs, COMPLETE_ATTR: True, COMMIT_ATTR: records.make_record(attrs, entries)})

    def abort(self) -> None:
        self._stage.abort()


class Hdf5Backend(Backend):
    """Format v1 in one HDF5 file."""

    name = "hdf5"

    def __init__(self, url: str, file: h5py.File, read_only: bool, temp_path: str | None) -> None:
        self.url = url
        self.read_only = read_only
        self._file = file
        self._temp_path = temp_path

    @property
    def path(self) -> str:
        """The dataset file."""
        return local_path(self.url)

    @classmethod
    def exists(cls, url: str, storage_options: JSONDict | None = None) -> bool:
        return os.path.exists(local_path(url))

    @classmethod
    def create(cls, url: str, root_attrs: JSONDict, overwrite: bool = False,
               storage_options: JSONDict | None = None) -> Hdf5Backend:
        path = local_path(url)
        if os.path.exists(path) and not overwrite:
            raise DatasetExistsError(f"{path} already exists (replacing it must be asked for)")
        temp = _temp_name(path)
        file = h5py.File(temp, "w", libver=LIBVER)
        encode_attrs(file, root_attrs)
        return cls(url, file, read_only=False, temp_path=temp)

    @classmethod
    def open(cls, url: str, read_only: bool = True, storage_options: JSONDict | None = None) -> Hdf5Backend:
        path = local_path(url)
        if not os.path.exists(path):
            raise DatasetNotFoundError(f"no dataset at {path}")
        try:
            if read_only:
                return cls(url, h5py.File(path, "r"), read_only=True, temp_path=None)
            temp = _temp_name(path)
            shutil.copyfile(path, temp)
            return cls(url, h5py.File(temp, "r+", libver=LIBVER), read_only=False, temp_path=temp)
        except OSError as exc:
            raise NotADatasetError(f"{path} is not a readable HDF5 file ({exc})") from None

    def _check_writable(self) -> None:
        if self.read_only:
            raise ReadOnlyError(f"{self.url} is open read-only; open it with mode='a' to write")

    def root_attrs(self) -> JSONDict:
        return decode_attrs(self._file)

    def set_root_attrs(self, attrs: JSONDict) -> None:
        self._check_writable()
        encode_attrs(self._file, attrs)

    def children(self, group: str) -> list[str]:
        node = self._file.get(group)
        if not isinstance(node, h5py.Group):
            return []
        return sorted(k for k, v in node.items() if isinstance(v, h5py.Group))

    def metadata_location(self, path: str) -> str:
        return f"{self.path}:/{path}"

    def raw_group_attrs(self, path: str) -> JSONDict | None:
        node = self._file.get(path)
        return decode_attrs(node) if isinstance(node, h5py.Group) else None

    def check_group(self, path: str, deep: bool = False) -> list[str]:
        record = self.commit_record(path)
        node = self._file.get(path)
        if record is None or not isinstance(node, h5py.Group):
            return []
        problems = []
        for name, entry in sorted((record.get("arrays") or {}).items()):
            dataset = node.get(name)
            if not isinstance(dataset, h5py.Dataset):
                continue  # reported against the record's array list
            stored = _storage(dataset)
            if any(entry.get(k) != v for k, v in stored.items() if k in entry):
                problems.append(f"{self.path}:/{path}/{name}: {stored['chunks']} chunks of {stored['stored_bytes']} "
                                f"bytes, but it was committed with {entry.get('chunks')} chunks of "
                                f"{entry.get('stored_bytes')} bytes")
        return problems

    def set_group_attrs(self, path: str, attrs: JSONDict) -> None:
        self._check_writable()
        encode_attrs(self._file.require_group(path), attrs)

    def arrays(self, path: str) -> dict[str, ArrayHandle]:
        node = self._file.get(path)
        if not isinstance(node, h5py.Group):
            return {}
        found: dict[str, ArrayHandle] = {}

        def visit(name: str, obj: Any) -> None:
            if isinstance(obj, h5py.Dataset) and not is_scale(obj):
                found[name] = Hdf5Array(obj)

        node.visititems(visit)
        return found

    def begin_group(self, parent: str, name: str, overwrite: bool) -> GroupWriter:
        self._check_writable()
        return Hdf5GroupWriter(self._file, parent, name, overwrite)

    def begin_update(self, parent: str, name: str) -> GroupWriter:
        self._check_writable()
        return Hdf5GroupUpdater(self._file, parent, name)

    def delete_group(self, path: str) -> None:
        self._check_writable()
        if path in self._file:
            del self._file[path]

    def commit(self) -> None:
        if self._temp_path is None:
            return
        self._file.close()
        os.replace(self._temp_path, self.path)
        self._temp_path = None
        self.read_only = True
        self._file = h5py.File(self.path, "r")

    def abort(self) -> None:
        if self._temp_path is None:
            return
        self._file.close()
        if os.path.exists(self._temp_path):
            os.remove(self._temp_path)
        self._temp_path = None
        self.read_only = True

    def close(self) -> None:
        if self._temp_path is not None:
            self.abort()
        if self._file.id.valid:
            self._file.close()


def _storage(dataset: h5py.Dataset) -> dict[str, int]:
    """How many chunks of a dataset are stored, and their bytes."""
    chunks = dataset.id.get_num_chunks() if dataset.chunks is not None else 0
    return {"chunks": int(chunks), "stored_bytes": int(dataset.id.get_storage_size())}


def _temp_name(path: str) -> str:
    directory, base = os.path.split(os.path.abspath(path))
    return os.path.join(directory, f".{base}{PARTIAL_PREFIX}{uuid.uuid4().hex[:12]}")
