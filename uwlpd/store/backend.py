"""The interface every storage backend implements, and how a backend is chosen.

A backend maps the logical tree of :mod:`uwlpd.store.layout` onto one storage technology.
It knows groups, arrays and JSON attributes; it knows nothing of TrialMeta or the catalog.
Writes of a group go through a :class:`GroupWriter` that makes the group visible only on
:meth:`GroupWriter.commit`.
"""

from __future__ import annotations

import abc
import os
from collections.abc import Iterator
from typing import Any, ClassVar, Protocol

import numpy as np

from uwlpd.errors import CorruptDataError, DatasetNotFoundError, UnsupportedBackendError
from uwlpd.store.layout import COMMIT_ATTR, COMPLETE_ATTR, PARTIAL_PREFIX, TRASH_PREFIX, ArraySpec, is_hidden

JSONDict = dict[str, Any]


class ArrayHandle(Protocol):
    """A stored array: metadata in memory, data read on indexing."""

    @property
    def shape(self) -> tuple[int, ...]: ...

    @property
    def dtype(self) -> np.dtype[Any]: ...

    @property
    def attrs(self) -> JSONDict: ...

    def __getitem__(self, key: Any) -> np.ndarray: ...


class GroupWriter(abc.ABC):
    """Builds one group (a trial or calibration) that becomes visible only on commit."""

    @abc.abstractmethod
    def create_array(
        self, spec: ArraySpec, shape: tuple[int, ...], attrs: JSONDict
    ) -> Any:
        """Create an array of ``spec`` and ``shape``; the result supports ``a[i:j] = block``."""

    @abc.abstractmethod
    def commit(self, attrs: JSONDict) -> None:
        """Write the group's attributes (``complete`` last) and make the group visible."""

    @abc.abstractmethod
    def abort(self) -> None:
        """Remove everything written so far; the dataset is as it was."""


class Backend(abc.ABC):
    """One storage technology holding a dataset."""

    name: ClassVar[str]
    url: str
    read_only: bool

    @classmethod
    @abc.abstractmethod
    def exists(cls, url: str, storage_options: JSONDict | None = None) -> bool:
        """Whether something (a dataset or not) exists at ``url`` (``storage_options``: of its
        fsspec file system, see :mod:`uwlpd.store.remote`)."""

    @classmethod
    @abc.abstractmethod
    def create(cls, url: str, root_attrs: JSONDict, overwrite: bool = False,
               storage_options: JSONDict | None = None) -> Backend:
        """Create a new, empty dataset with ``root_attrs`` and open it for writing."""

    @classmethod
    @abc.abstractmethod
    def open(cls, url: str, read_only: bool = True, storage_options: JSONDict | None = None) -> Backend:
        """Open an existing store (raises :class:`DatasetNotFoundError` if absent)."""

    @abc.abstractmethod
    def root_attrs(self) -> JSONDict:
        """The root group's attributes."""

    @abc.abstractmethod
    def set_root_attrs(self, attrs: JSONDict) -> None:
        """Replace the root group's attributes."""

    @abc.abstractmethod
    def children(self, group: str) -> list[str]:
        """Names of the groups directly under ``group`` (hidden partial writes included)."""

    @abc.abstractmethod
    def raw_group_attrs(self, path: str) -> JSONDict | None:
        """Every attribute of the group at ``path``, its commit record included; ``None`` if there
        is no such group."""

    def group_attrs(self, path: str) -> JSONDict | None:
        """Attributes of the group at ``path`` without its commit record, ``None`` if there is no
        such group."""
        attrs = self.raw_group_attrs(path)
        if attrs is not None:
            attrs.pop(COMMIT_ATTR, None)
        return attrs

    @abc.abstractmethod
    def set_group_attrs(self, path: str, attrs: JSONDict) -> None:
        """Create the group at ``path`` if needed and replace its attributes."""

    @abc.abstractmethod
    def arrays(self, path: str) -> dict[str, ArrayHandle]:
        """Every array below the group at ``path``, by path relative to it (``labels/liquid``)."""

    @abc.abstractmethod
    def begin_group(self, parent: str, name: str, overwrite: bool) -> GroupWriter:
        """Start writing group ``parent/name``; ``overwrite`` replaces one that exists."""

    @abc.abstractmethod
    def delete_group(self, path: str) -> None:
        """Delete the group at ``path`` and everything in it (no error if absent)."""

    def begin_update(self, parent: str, name: str) -> GroupWriter:
        """Start adding or replacing arrays of the committed group ``parent/name``.

        The returned writer's :meth:`GroupWriter.create_array` adds an array (or replaces one of
        the same name); :meth:`GroupWriter.commit` writes the group's record, now listing the old
        arrays and the new ones, and makes the change visible at once; :meth:`GroupWriter.abort`
        (or a crash) leaves the group as it was.

        Raises:
            NotImplementedError: the backend cannot update a group in place (the caller rewrites it).
        """
        raise NotImplementedError(f"{self.name} at {self.url} cannot add arrays to a committed group")

    def complete_children(self, group: str) -> list[str]:
        """Names of the committed groups directly under ``group``, sorted: staging is left out,
        and a group whose attributes cannot be read counts as committed (opening it raises)."""
        out = []
        for name in self.children(group):
            if is_hidden(name):
                continue
            try:
                attrs = self.group_attrs(f"{group}/{name}") or {}
            except CorruptDataError:
                out.append(name)
                continue
            if attrs.get(COMPLETE_ATTR) is True:
                out.append(name)
        return out

    def staging_children(self, group: str) -> list[str]:
        """Names under ``group`` of groups being written or replaced (``.partial-*``, ``.trash-*``)."""
        return [n for n in self.children(group) if n.startswith((PARTIAL_PREFIX, TRASH_PREFIX))]

    def remove_staging(self, group: str) -> list[str]:
        """Delete :meth:`staging_children` (only while holding the dataset's lock: they may be a
        running writer's work). Returns their names."""
        names = self.staging_children(group)
        for name in names:
            self.delete_group(f"{group}/{name}")
        return names

    def commit_record(self, path: str) -> JSONDict | None:
        """The commit record of the group at ``path`` (:mod:`uwlpd.store.commit`); ``None``: none
        (a group written before format 1.3, or no such group)."""
        record = (self.raw_group_attrs(path) or {}).get(COMMIT_ATTR)
        return record if isinstance(record, dict) else None

    def check_group(self, path: str, deep: bool = False) -> list[str]:
        """Problems of the stored bytes of a committed group against its record, naming files."""
        return []

    def stray_children(self, group: str) -> list[str]:
        """Names under ``group`` that hold data but no readable group metadata (not hidden)."""
        return []

    def metadata_location(self, path: str) -> str:
        """Where the group at ``path`` keeps its metadata, for messages."""
        return f"{self.url}:/{path}"

    def commit(self) -> None:  # noqa: B027 - optional hook
        """Make every committed group durable (HDF5 renames its file into place here)."""

    def abort(self) -> None:  # noqa: B027 - optional hook
        """Drop uncommitted work (HDF5 removes its temporary file)."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release files and handles."""

    def iter_arrays(self, path: str) -> Iterator[tuple[str, ArrayHandle]]:
        """``(name, array)`` pairs below ``path``, sorted by name."""
        yield from sorted(self.arrays(path).items())


HDF5_SUFFIXES = (".h5", ".hdf5", ".hdf")


def is_remote(url: str) -> bool:
    """Whether ``url`` names a non-local fsspec location."""
    return "://" in url and not url.startswith("file://")


def local_path(url: str) -> str:
    """The file system path of a local ``url`` (plain path or ``file://``)."""
    return url[len("file://"):] if url.startswith("file://") else url


def _looks_hdf5(path: str) -> bool:
    try:
        with open(path, "rb") as fh:
            return fh.read(8) == b"\x89HDF\r\n\x1a\n"
    except OSError:
        return False


def detect_format(url: str, *, for_create: bool = False) -> str:
    """The backend name for ``url``: ``"hdf5"`` by suffix or content, else ``"zarr"``."""
    url = os.fspath(url)
    if url.lower().endswith(HDF5_SUFFIXES):
        return "hdf5"
    if not is_remote(url) and not for_create:
        path = local_path(url)
        if os.path.isfile(path):
            if _looks_hdf5(path):
                return "hdf5"
            raise UnsupportedBackendError(f"{path} is a file but not an HDF5 file; not a dataset")
        if not os.path.exists(path):
            raise DatasetNotFoundError(f"no dataset at {path}")
    return "zarr"


def backend_class(name: str) -> type[Backend]:
    """The backend class registered under ``name`` (``"zarr"`` or ``"hdf5"``)."""
    from uwlpd.store.hdf5_backend import Hdf5Backend
    from uwlpd.store.zarr_backend import ZarrBackend

    backends: dict[str, type[Backend]] = {"zarr": ZarrBackend, "hdf5": Hdf5Backend}
    try:
        return backends[name]
    except KeyError:
        raise UnsupportedBackendError(
            f"unknown dataset format {name!r}; choose one of: {', '.join(sorted(backends))}"
        ) from None
