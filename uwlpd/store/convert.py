"""Lossless copies between datasets and backends (``uwlpd convert``)."""

from __future__ import annotations

import os
from collections.abc import Callable

import fsspec

from uwlpd.errors import UwlpdError
from uwlpd.store import layout
from uwlpd.store.backend import detect_format
from uwlpd.store.dataset import Dataset, open_dataset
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
    format: str | None = None, progress: Callable[[str], None] | None = None,
) -> int:
    """Copy a dataset into a new one, arrays and attributes unchanged.

    Args:
        source: dataset to read.
        destination: the new dataset; must not exist. Its format comes from ``format`` or the
            suffix (``.h5``/``.hdf5`` -> HDF5, anything else Zarr).
        progress: called with each trial id after it is written.

    Returns:
        The number of trials copied. On failure nothing is left at ``destination``.
    """
    source, destination = os.fspath(source), os.fspath(destination)
    if os.path.abspath(source) == os.path.abspath(destination):
        raise UwlpdError(f"source and destination are the same: {source}")
    kind = format or detect_format(destination, for_create=True)
    with open_dataset(source) as src:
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
