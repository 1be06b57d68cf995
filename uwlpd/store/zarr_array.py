"""Reading a stored Zarr array: frames straight from local shards, everything else through zarr.

A trial committed with a record (format 1.3, :mod:`uwlpd.store.commit`) passes the files the
record lists: a listed shard that is missing, or whose size or crc32c differ from the record,
is a :class:`~uwlpd.errors.CorruptDataError`; so is any chunk zarr itself fails to decode.
"""

from __future__ import annotations

import dataclasses
import operator
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import zarr

from uwlpd.errors import CorruptDataError
from uwlpd.store.backend import JSONDict
from uwlpd.store.checksum import file_checksum
from uwlpd.store.zarr_direct import ShardLayout, shard_layout
from uwlpd.store.zarr_reads import read_frame, read_frames


def frame_selection(key: Any, shape: tuple[int, ...]) -> tuple[Sequence[int], tuple[Any, ...], bool] | None:
    """Split an indexing key into frames (axis 0) and the indexing of each frame.

    Args:
        key: what was passed to ``a[key]``.
        shape: the array's shape.

    Returns:
        ``(frames, rest, single)``: the frames to read (valid indices, in the order asked), the
        basic index to apply to the stacked frames after the frame axis, and whether axis 0
        was an integer (dropped from the result); ``None`` when the key is anything else
        (masks, several index arrays, out-of-range frames): zarr handles those. Axis 0 may be
        an integer, a slice of any step, or a list or 1-D integer array of frames (a batch).
    """
    rest: tuple[Any, ...] = ()
    if isinstance(key, tuple):
        if not key:
            return range(shape[0]), (), False
        key, rest = key[0], key[1:]
        if key is Ellipsis or not _basic_rest(rest, len(shape) - 1):
            return None
    if key is Ellipsis:
        return range(shape[0]), (), False
    if isinstance(key, slice):
        if key.step is not None and (not isinstance(key.step, (int, np.integer)) or key.step == 0):
            return None
        return range(*key.indices(shape[0])), rest, False
    if isinstance(key, list) or (isinstance(key, np.ndarray) and key.ndim):
        frames = _frame_list(key, shape[0])
        return None if frames is None else (frames, rest, False)
    if isinstance(key, (bool, np.bool_)):
        return None
    try:
        frame = operator.index(key)
    except TypeError:
        return None
    frame = frame + shape[0] if frame < 0 else frame
    if not 0 <= frame < shape[0]:
        return None
    return range(frame, frame + 1), rest, True


def _frame_list(key: list[Any] | np.ndarray, frames: int) -> list[int] | None:
    """A non-empty list or 1-D integer array of frame indices (negative ones from the end), or ``None``."""
    if isinstance(key, np.ndarray):
        if key.ndim != 1 or key.dtype.kind not in "iu":
            return None
        key = key.tolist()
    if not key or any(isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)) for i in key):
        return None
    out = [int(i) + frames if i < 0 else int(i) for i in key]
    return out if all(0 <= i < frames for i in out) else None


def _basic_rest(rest: tuple[Any, ...], ndim: int) -> bool:
    ellipses = 0
    for k in rest:
        if k is Ellipsis:
            ellipses += 1
        elif isinstance(k, slice):
            if k.step is not None and (not isinstance(k.step, (int, np.integer)) or k.step == 0):
                return False
        elif isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)):
            return False
    return ellipses <= 1 and len(rest) - ellipses <= ndim


SMALL_FILE_BYTES = 1 << 20
"""Committed files read through zarr up to this size have their checksum checked on first read."""
_small_ok: set[tuple[str, int, int, int]] = set()


def _verified_small(path: str, checksum: int) -> bool:
    """Whether a small committed file's checksum matches (once per file version and process)."""
    st = os.stat(path)
    key = (path, st.st_ino, st.st_mtime_ns, st.st_size)
    if key in _small_ok:
        return True
    if file_checksum(path)[1] != checksum:
        return False
    if len(_small_ok) > 1 << 16:
        _small_ok.clear()
    _small_ok.add(key)
    return True


class ZarrArray:
    """An :class:`ArrayHandle` over a zarr array.

    Integer, slice and integer-list keys on the frame axis (optionally followed by basic
    indexing of each frame) of a local sharded array are read directly from the shard files
    (:mod:`uwlpd.store.zarr_reads`, in parallel); every other key goes through zarr.
    """

    def __init__(self, array: zarr.Array[Any], committed: Mapping[str, tuple[int, int]] | None = None,
                 directory: str | None = None) -> None:
        self._array = array
        self._layout: ShardLayout | None = shard_layout(array)
        self._directory = directory
        self._committed = dict(committed or {})
        if self._layout is not None and self._committed:
            shards = {}
            for shard in range(self._layout.num_shards):
                entry = self._committed.get(self._layout.chunk_key(shard))
                if entry is not None:
                    shards[shard] = entry
            self._layout = dataclasses.replace(self._layout, committed=shards)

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
    def zarr_array(self) -> zarr.Array[Any]:
        """The underlying zarr array."""
        return self._array

    @property
    def layout(self) -> ShardLayout | None:
        """How the frames are stored, for the direct path (``None``: zarr reads them)."""
        return self._layout

    @property
    def direct(self) -> bool:
        """Whether frame reads bypass zarr (local sharded array of a supported layout)."""
        return self._layout is not None

    def __getitem__(self, key: Any) -> np.ndarray:
        if self._layout is not None:
            if type(key) is int and 0 <= key < self._layout.shape[0]:  # one frame: the random read's path
                return read_frame(self._layout, key)
            selection = frame_selection(key, self._layout.shape)
            if selection is not None:
                frames, rest, single = selection
                data = read_frames(self._layout, frames)
                if single:
                    data = data.reshape(self._layout.shape[1:])
                elif rest:
                    rest = (slice(None), *rest)
                return np.ascontiguousarray(data[rest]) if rest else data
        self._check_committed_files()
        try:
            return np.asarray(self._array[key])
        except (IndexError, TypeError):
            raise
        except Exception as exc:  # a chunk zarr cannot decode: a crc32c mismatch, a truncated file
            where = self._directory or self._array.path
            raise CorruptDataError(f"array {where} cannot be read ({type(exc).__name__}: {exc}); the data is "
                                   "damaged: re-write the trial or restore the file") from None

    def _check_committed_files(self) -> None:
        """Committed files that are missing or of another size (zarr would read fill values)."""
        if self._directory is None:
            return
        for rel, (size, checksum) in self._committed.items():
            path = os.path.join(self._directory, rel)
            try:
                actual = os.path.getsize(path)
            except OSError:
                raise CorruptDataError(f"{path} is missing, but its trial was committed with it; restore the "
                                       "file or re-write the trial") from None
            if actual != size:
                raise CorruptDataError(f"{path} has {actual} bytes, but its trial was committed with {size}; "
                                       "restore the file or re-write the trial")
            if size <= SMALL_FILE_BYTES and not _verified_small(path, checksum):
                raise CorruptDataError(f"{path} differs from the file its trial was committed with (replaced or "
                                       "damaged); restore the file or re-write the trial")


