"""Lossless copies between datasets and backends (``uwlpd convert``)."""

from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Callable

import fsspec

from uwlpd.errors import DatasetExistsError, UwlpdError
from uwlpd.store import layout
from uwlpd.store.backend import backend_class, detect_format, is_remote, local_path
from uwlpd.store.dataset import Dataset, open_dataset
from uwlpd.store.lock import acquire_lock
from uwlpd.store.writer import DatasetWriter


def copy_trials(
    source: Dataset, writer: DatasetWriter, *, overwrite: bool = False,
    progress: Callable[[str], None] | None = None,
) -> int:
    """Copy every calibration the writer lacks and every complete trial, unchanged.

    Returns:
        The number of trials copied.
    """
    have = set(writer.backend.children(layout.CALIBRATIONS))
    for cid in source.calibration_ids:
        if cid not in have:
            cal = source.calibration(cid)
            writer.add_calibration(cal.meta, cal.points_color, cal.points_thermal)
    for tid in source.trial_ids:
        trial = source.trial(tid)
        writer.add_trial(
            trial.meta, {n: a.handle for n, a in trial.arrays.items()},
            array_attrs={n: a.attrs for n, a in trial.arrays.items()}, overwrite=overwrite,
        )
        if progress is not None:
            progress(tid)
    return len(source.trial_ids)


def convert_dataset(
    source: str | os.PathLike[str], destination: str | os.PathLike[str], *,
    format: str | None = None, progress: Callable[[str], None] | None = None, wait_s: float = 0.0,
) -> int:
    """Copy a dataset into a new one, arrays and attributes unchanged.

    The destination's lock is held throughout. A local Zarr destination is built under a hidden
    name beside it (``.<name>.partial-<hex>``) and renamed into place when complete; an HDF5 one
    is written to a hidden temporary file that replaces nothing until complete. So an
    interrupted convert leaves nothing at ``destination``; its leftovers are removed by the next
    writer of ``destination`` (a rerun), and reported by ``uwlpd validate``.

    Args:
        source: dataset to read.
        destination: the new dataset; must not exist. Its format comes from ``format`` or the
            suffix (``.h5``/``.hdf5`` -> HDF5, anything else Zarr).
        progress: called with each trial id after it is written.
        wait_s: how long to wait for another writer of ``destination``, s.

    Returns:
        The number of trials copied. On failure nothing is left at ``destination``.

    Raises:
        DatasetExistsError: ``destination`` exists. DatasetLockedError: another writer has it.
    """
    source, destination = os.fspath(source), os.fspath(destination)
    if os.path.abspath(source) == os.path.abspath(destination):
        raise UwlpdError(f"source and destination are the same: {source}")
    kind = format or detect_format(destination, for_create=True)
    with acquire_lock(destination, wait_s=wait_s), open_dataset(source) as src:
        if backend_class(kind).exists(destination):
            raise DatasetExistsError(f"{destination} already exists; convert writes a new dataset")
        if kind == "zarr" and not is_remote(destination):
            return _convert_staged(src, local_path(destination), progress)
        writer = DatasetWriter.create(destination, src.info, format=kind)
        try:
            with writer:
                writer.backend.set_root_attrs(src.backend.root_attrs())
                return copy_trials(src, writer, progress=progress)
        except BaseException:
            if kind == "zarr":
                fs, path = fsspec.core.url_to_fs(destination)
                if fs.exists(path):
                    fs.rm(path, recursive=True)
            raise


def _convert_staged(src: Dataset, destination: str, progress: Callable[[str], None] | None) -> int:
    stage = layout.sibling(destination, layout.PARTIAL_PREFIX, uuid.uuid4().hex[:12])
    try:
        with DatasetWriter.create(stage, src.info, format="zarr") as writer:
            writer.backend.set_root_attrs(src.backend.root_attrs())
            count = copy_trials(src, writer, progress=progress)
        os.rename(stage, destination)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    return count
