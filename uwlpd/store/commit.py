"""Commit records (format 1.3): what a trial or calibration held when it was committed.

A group's record is written last, with its ``complete`` attribute, in the group's own
attributes under :data:`~uwlpd.store.layout.COMMIT_ATTR`::

    {"record_version": 1,
     "attrs_crc32c": crc32c of the canonical JSON of the group's metadata attributes,
     "arrays": {name: {"shape": [...], "dtype": "<u2", "codec": {"cname", "clevel", "shuffle"},
                       ...backend extras (HDF5: "chunks", "stored_bytes")}},
     "checksum": "crc32",
     "files": {path relative to the group: [size in bytes, checksum]} (local Zarr; absent elsewhere)}

The file checksum is CRC-32 (zlib), not crc32c: see :mod:`uwlpd.store.checksum` for why.

``uwlpd validate`` checks each committed group against its record: every listed file present
with its size and checksum, no file that is not listed, the arrays' shapes and dtypes, the
metadata's crc32c. Readers use the record too: a listed shard that is missing or whose bytes
differ is a :class:`~uwlpd.errors.CorruptDataError`, never fill values.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from typing import Any

import crc32c
import numpy as np

from uwlpd.store import layout
from uwlpd.store.checksum import ALGORITHM, file_checksum

RECORD_VERSION = 1


def canonical_json(value: Any) -> bytes:
    """Sorted-key, compact JSON: the bytes a checksum of a JSON value covers."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=True).encode()


def attrs_crc(attrs: Mapping[str, Any]) -> int:
    """crc32c of a group's metadata attributes (those of the store left out)."""
    return int(crc32c.crc32c(canonical_json(layout.meta_attrs(attrs))))


def file_crc(path: str) -> tuple[int, int]:
    """``(size, checksum)`` of a file's bytes (:mod:`uwlpd.store.checksum`)."""
    return file_checksum(path)


def array_entry(shape: tuple[int, ...], dtype: Any, codec: layout.Codec, **extra: Any) -> dict[str, Any]:
    """One array's entry in a record."""
    return {"shape": [int(s) for s in shape], "dtype": np.dtype(dtype).str,
            "codec": {"cname": codec.cname, "clevel": codec.clevel, "shuffle": codec.shuffle}, **extra}


def make_record(attrs: Mapping[str, Any], arrays: Mapping[str, dict[str, Any]],
                directory: str | None = None, known: Mapping[str, tuple[int, int]] | None = None) -> dict[str, Any]:
    """The record of a group about to be committed.

    Args:
        directory: list the group's files (local Zarr). known: ``(size, checksum)`` of files
            whose bytes the writer checksummed as it wrote them (relative paths); the others are read.
    """
    record: dict[str, Any] = {"record_version": RECORD_VERSION, "attrs_crc32c": attrs_crc(attrs),
                              "arrays": dict(sorted(arrays.items()))}
    if directory is not None:
        sums = dict(known or {})
        record["checksum"] = ALGORITHM
        record["files"] = {rel: list(sums.get(rel) or file_crc(os.path.join(directory, rel)))
                           for rel in group_files(directory)}
    return record


def group_files(directory: str) -> list[str]:
    """Files of a Zarr group directory relative to it, its own ``zarr.json`` left out, sorted."""
    out = []
    for root, _dirs, names in os.walk(directory):
        for name in names:
            rel = os.path.relpath(os.path.join(root, name), directory).replace(os.sep, "/")
            if rel != "zarr.json":
                out.append(rel)
    return sorted(out)


def record_files(record: Mapping[str, Any] | None, prefix: str) -> dict[str, tuple[int, int]]:
    """The files a record lists under ``prefix/`` (an array's directory), by path relative to it."""
    files = (record or {}).get("files")
    if not isinstance(files, dict):
        return {}
    start = f"{prefix}/"
    out = {}
    for rel, entry in files.items():
        if isinstance(rel, str) and rel.startswith(start) and isinstance(entry, list) and len(entry) == 2:
            out[rel[len(start):]] = (int(entry[0]), int(entry[1]))
    return out


def check_files(directory: str, record: Mapping[str, Any], where: str, *, crc: bool = True) -> list[str]:
    """Problems of a Zarr group directory against its record: missing, changed and unlisted files."""
    files = record.get("files")
    if not isinstance(files, dict):
        return []
    problems = []
    for rel, entry in sorted(files.items()):
        path = os.path.join(directory, rel)
        size, stored = int(entry[0]), int(entry[1])
        try:
            actual = os.path.getsize(path)
        except OSError:
            problems.append(f"{path}: missing; {where} was committed with it ({size} bytes)")
            continue
        if actual != size:
            problems.append(f"{path}: {actual} bytes, but {where} was committed with {size} bytes "
                            "(truncated or replaced)")
        elif crc and file_crc(path)[1] != stored:
            problems.append(f"{path}: its bytes differ from those {where} was committed with "
                            f"(checksum {file_crc(path)[1]:08x}, recorded {stored:08x}; replaced or damaged)")
    for rel in group_files(directory):
        if rel not in files and not rel.endswith(layout.ZARR_TEMP_SUFFIX):  # an interrupted write: a leftover
            problems.append(f"{os.path.join(directory, rel)}: not part of {where} as committed (an extra file)")
    return problems


def check_record(record: Mapping[str, Any], attrs: Mapping[str, Any], arrays: Mapping[str, Any],
                 where: str, metadata: str) -> list[str]:
    """Problems of a group's attributes and arrays (name -> object with shape, dtype) against its record.

    Args:
        where: the group, for messages (``trial 'r0'``). metadata: the file holding its attributes.
    """
    problems = []
    if record.get("attrs_crc32c") != attrs_crc(attrs):
        problems.append(f"{metadata}: the metadata of {where} differs from what was committed "
                        "(crc32c mismatch; edited or damaged)")
    listed = record.get("arrays")
    listed = listed if isinstance(listed, dict) else {}
    for name, entry in sorted(listed.items()):
        array = arrays.get(name)
        if array is None:
            continue  # reported by whoever opens the group (Dataset.trial, the calibration checks)
        shape = [int(s) for s in array.shape]
        dtype = np.dtype(array.dtype).str
        if entry.get("shape") != shape or entry.get("dtype") != dtype:
            problems.append(f"{where}: array {name!r} is {dtype} {shape}, but was committed as "
                            f"{entry.get('dtype')} {entry.get('shape')}")
    for name in sorted(set(arrays) - set(listed)):
        problems.append(f"{where}: array {name!r} is not part of it as committed (an extra array)")
    return problems
