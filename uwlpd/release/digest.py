"""Content digests of trials and calibrations, independent of how they are encoded.

An array's digest covers its name, dtype (little-endian), shape, attributes (canonical JSON)
and its decoded values in C order, read :data:`~uwlpd.store.layout.SHARD_FRAMES` frames at a
time. A group's attribute digest covers its attributes as canonical JSON (``complete`` left
out). So re-encoding a trial (other codecs, chunks, Zarr or HDF5) keeps its digest, and a
changed label, value or attribute changes it.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from uwlpd.progress import Progress, ProgressTask
from uwlpd.release.manifest import RecordDigest, canonical_json
from uwlpd.store import layout
from uwlpd.store.backend import ArrayHandle, Backend

DIGEST_ROWS = layout.SHARD_FRAMES
"""Rows along axis 0 decoded per read while digesting an array."""


def array_digest(name: str, array: ArrayHandle) -> str:
    """sha256 over an array's name, dtype, shape, attributes and decoded values."""
    dtype = np.dtype(array.dtype).newbyteorder("<")
    shape = tuple(int(s) for s in array.shape)
    header = {"name": name, "dtype": dtype.str, "shape": list(shape), "attrs": array.attrs}
    digest = hashlib.sha256(canonical_json(header))
    if not shape:
        digest.update(np.ascontiguousarray(array[()], dtype=dtype).tobytes())
        return digest.hexdigest()
    for start in range(0, shape[0], DIGEST_ROWS):
        block = np.ascontiguousarray(array[start:start + DIGEST_ROWS], dtype=dtype)
        digest.update(block.data.cast("B"))
    return digest.hexdigest()


def attrs_digest(attrs: Mapping[str, Any]) -> str:
    """sha256 of a group's attributes as canonical JSON, ``complete`` left out."""
    return hashlib.sha256(canonical_json(_content_attrs(attrs))).hexdigest()


def _content_attrs(attrs: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in attrs.items() if k != layout.COMPLETE_ATTR}


def combine(attrs: str, arrays: Mapping[str, str]) -> str:
    """The digest of a whole record from its attribute and array digests."""
    record = {"attrs": attrs, "arrays": dict(sorted(arrays.items()))}
    return hashlib.sha256(canonical_json(record)).hexdigest()


def group_digest(backend: Backend, path: str) -> RecordDigest:
    """The :class:`RecordDigest` of the group (trial or calibration) at ``path``."""
    attrs = attrs_digest(backend.group_attrs(path) or {})
    arrays = {name: array_digest(name, handle) for name, handle in backend.iter_arrays(path)}
    return RecordDigest(digest=combine(attrs, arrays), attrs=attrs, arrays=arrays)


def dataset_digests(
    backend: Backend, trial_ids: list[str], calibration_ids: list[str], *,
    workers: int = 2, progress: Progress | None = None,
) -> tuple[dict[str, RecordDigest], dict[str, RecordDigest]]:
    """Digests of every listed trial and calibration of an opened store, in parallel.

    ``progress`` gets a ``"digests"`` task in records (trials, then calibrations), each event
    naming the record (``"trial ID"``, ``"calibration ID"``), from the calling thread.

    Returns:
        ``(trials, calibrations)``: id -> :class:`RecordDigest`, sorted by id.
    """
    jobs: list[tuple[str, str, Callable[[], RecordDigest]]] = [
        ("trial", t, _job(backend, layout.trial_path(t))) for t in trial_ids
    ] + [("calibration", c, _job(backend, layout.calibration_path(c))) for c in calibration_ids]
    trials: dict[str, RecordDigest] = {}
    calibrations: dict[str, RecordDigest] = {}
    counter = ProgressTask(progress, "digests", len(jobs), "record")
    with ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        for (kind, rid, _fn), result in zip(jobs, pool.map(lambda j: j[2](), jobs), strict=True):
            (trials if kind == "trial" else calibrations)[rid] = result
            counter.advance(item=f"{kind} {rid}")
    return dict(sorted(trials.items())), dict(sorted(calibrations.items()))


def _job(backend: Backend, path: str) -> Callable[[], RecordDigest]:
    return lambda: group_digest(backend, path)
