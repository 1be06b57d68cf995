"""Copies between datasets and backends (``uwlpd convert``), optionally re-encoding color.

Every array is copied unchanged except color when ``color_codec`` names another codec than the
source's: then the decoded source frames are encoded with it (``uwlpd convert SRC DST --color-codec
jpeg:95``). Lossy color kept in its codec is copied shard by shard, not encoded again
(:meth:`uwlpd.store.zarr_backend.ShardedArrayWriter.copy_stored`). Labels, depth and thermal are
always copied as they are.
"""

from __future__ import annotations

import logging
import os
import shutil
import uuid

from uwlpd.errors import (
    DatasetExistsError,
    DatasetNotFoundError,
    NotADatasetError,
    UnsupportedBackendError,
    UwlpdError,
)
from uwlpd.meta.color_codec import LOSSLESS, ColorCodec, parse_color_codec
from uwlpd.meta.version import FORMAT_VERSION
from uwlpd.progress import Progress, ProgressTask
from uwlpd.store import layout
from uwlpd.store.backend import backend_class, detect_format, is_remote, local_path
from uwlpd.store.dataset import Dataset, open_dataset
from uwlpd.store.lock import acquire_lock
from uwlpd.store.opening import check_color_codec, read_color_codec
from uwlpd.store.remote import StorageOptions, options_dict, url_to_fs
from uwlpd.store.writer import DatasetWriter

logger = logging.getLogger(__name__)

REPLACED_INFIX = ".replaced-"
"""``.<name>.replaced-<hex>`` beside a Zarr dataset: the old dataset while ``convert --overwrite``
renames the new one into place (removed right after; left whole if the convert is killed between)."""


def copy_trials(
    source: Dataset, writer: DatasetWriter, *, overwrite: bool = False, progress: Progress | None = None,
) -> int:
    """Copy every calibration the writer lacks and every complete trial, unchanged.

    ``progress`` gets a ``"copy"`` task in trials, each event naming the trial just written.

    Returns:
        The number of trials copied.
    """
    return _copy_trials(source, writer, overwrite, ProgressTask(progress, "copy", len(source.trial_ids), "trial"))


def _copy_trials(source: Dataset, writer: DatasetWriter, overwrite: bool, counter: ProgressTask) -> int:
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
        counter.advance(item=tid)
    return len(source.trial_ids)


def convert_dataset(
    source: str | os.PathLike[str], destination: str | os.PathLike[str], *,
    format: str | None = None, progress: Progress | None = None, wait_s: float = 0.0,
    overwrite: bool = False, color_codec: ColorCodec | str | None = None,
    storage_options: StorageOptions | None = None,
) -> int:
    """Copy a dataset into a new one, arrays and attributes unchanged (color re-encoded on request).

    The destination's lock is held throughout. A local Zarr destination is built under a hidden
    name beside it (``.<name>.partial-<hex>``) and renamed into place when complete; an HDF5 one
    is written to a hidden temporary file that replaces nothing until complete. So an
    interrupted convert leaves nothing at ``destination``; its leftovers are removed by the next
    writer of ``destination`` (a rerun), and reported by ``uwlpd validate``.

    With ``overwrite``, an existing dataset at a local ``destination`` is replaced only once the
    new one is complete: HDF5 by renaming the finished temporary file over it; Zarr by renaming
    the old directory aside (``.<name>.replaced-<hex>``), the finished stage into place, then
    removing the old one (a convert killed between the two renames leaves the old dataset whole
    under that hidden name, to be renamed back by hand). Anything at ``destination`` that is not
    a uwlpd dataset is never replaced.

    Args:
        source: dataset to read.
        destination: the new dataset; must not exist unless ``overwrite``. Its format comes from
            ``format`` or the suffix (``.h5``/``.hdf5`` -> HDF5, anything else Zarr).
        progress: gets a ``"convert"`` task in trials (``total``: the source's complete trials),
            each event naming the trial just written.
        wait_s: how long to wait for another writer of ``destination``, s.
        overwrite: replace a dataset at ``destination`` (local only), as above.
        color_codec: how ``destination`` stores color (``"jpeg:95"``). Default: as the source does,
            for a Zarr destination; lossless for HDF5, which holds only lossless color (the source's
            decoded pixels, exactly).
        storage_options: of the fsspec file system of a remote ``source`` or ``destination``
            (:mod:`uwlpd.store.remote`); never logged.

    Returns:
        The number of trials copied. On failure nothing is left at ``destination``.

    Raises:
        DatasetExistsError: ``destination`` exists (without ``overwrite``, or it is not a uwlpd
            dataset, or it is remote). DatasetLockedError: another writer has it.
        ColorCodecError: ``color_codec`` is malformed, or lossy for an HDF5 destination.
    """
    source, destination = os.fspath(source), os.fspath(destination)
    if os.path.abspath(source) == os.path.abspath(destination):
        raise UwlpdError(f"source and destination are the same: {source}")
    kind = format or detect_format(destination, for_create=True)
    if color_codec is not None:
        check_color_codec(parse_color_codec(color_codec), kind, destination)
    so = options_dict(storage_options)
    with acquire_lock(destination, wait_s=wait_s, storage_options=so), \
            open_dataset(source, storage_options=so) as src:
        replace = backend_class(kind).exists(destination, storage_options=so)
        if replace:
            _check_replaceable(source, destination, overwrite)
        codec = parse_color_codec(color_codec) if color_codec is not None else \
            read_color_codec(src.backend) if kind == "zarr" else LOSSLESS
        logger.info("convert %s -> %s (%s, %d trials%s%s)", source, destination, kind, len(src.trial_ids),
                    "" if codec.kind == "lossless" else f", color as {codec}",
                    ", replacing the existing dataset" if replace else "")
        counter = ProgressTask(progress, "convert", len(src.trial_ids), "trial")
        if kind == "zarr" and not is_remote(destination):
            return _convert_staged(src, local_path(destination), counter, replace, codec)
        writer = DatasetWriter.create(destination, src.info, format=kind, overwrite=replace, color_codec=codec,
                                      storage_options=so)
        try:
            with writer:
                writer.backend.set_root_attrs(_root_attrs(src, codec))
                return _copy_trials(src, writer, False, counter)
        except BaseException:
            if kind == "zarr":
                fs, path = url_to_fs(destination, so)
                if fs.exists(path):
                    fs.rm(path, recursive=True)
            raise


def _root_attrs(src: Dataset, codec: ColorCodec) -> dict[str, object]:
    """The source's root attributes with the destination's format version and color codec."""
    attrs = {k: v for k, v in src.backend.root_attrs().items() if k != layout.COLOR_CODEC_ATTR}
    attrs[layout.FORMAT_ATTR] = FORMAT_VERSION
    if codec.kind != "lossless":
        attrs[layout.COLOR_CODEC_ATTR] = str(codec)
    return attrs


def _check_replaceable(source: str, destination: str, overwrite: bool) -> None:
    """Raise unless ``destination`` may be replaced: asked for, local, a uwlpd dataset, not holding ``source``."""
    if not overwrite:
        raise DatasetExistsError(f"{destination} already exists; convert writes a new dataset")
    if is_remote(destination):
        raise DatasetExistsError(f"{destination} already exists and is remote: convert replaces only local "
                                 "datasets; remove it first")
    inside = os.path.commonpath([os.path.abspath(source), os.path.abspath(destination)])
    if inside == os.path.abspath(destination):
        raise DatasetExistsError(f"{destination} holds the source {source}; it is not replaced")
    try:
        open_dataset(destination).close()
    except (NotADatasetError, UnsupportedBackendError, DatasetNotFoundError) as exc:
        raise DatasetExistsError(f"{destination} exists and is not a uwlpd dataset ({exc}); "
                                 "it is not replaced") from None
    except UwlpdError:
        pass  # a damaged or newer dataset: still a dataset, and replacing it is what was asked


def _convert_staged(src: Dataset, destination: str, counter: ProgressTask, replace: bool,
                    codec: ColorCodec) -> int:
    stage = layout.sibling(destination, layout.PARTIAL_PREFIX, uuid.uuid4().hex[:12])
    try:
        with DatasetWriter.create(stage, src.info, format="zarr", color_codec=codec) as writer:
            writer.backend.set_root_attrs(_root_attrs(src, codec))
            count = _copy_trials(src, writer, False, counter)
        if replace:
            _swap_into_place(stage, destination)
        else:
            os.rename(stage, destination)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    return count


def _swap_into_place(stage: str, destination: str) -> None:
    """Rename the old dataset aside, the complete ``stage`` into place, then remove the old one."""
    old = layout.sibling(destination, REPLACED_INFIX, uuid.uuid4().hex[:12])
    os.rename(destination, old)
    try:
        os.rename(stage, destination)
    except BaseException:
        os.rename(old, destination)
        raise
    logger.debug("replaced %s; removing the old dataset (%s)", destination, old)
    shutil.rmtree(old, ignore_errors=True)
