"""Writing datasets: trials, calibrations and derived arrays, each visible only once complete.

:class:`DatasetWriter` is the one way to change a dataset (:class:`~uwlpd.store.Dataset` only
reads): it holds the dataset's lock, stages every group and commits it with its record
(:mod:`uwlpd.store.commit`), and removes what interrupted writes left (:meth:`remove_staging`).
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import os
from collections.abc import Mapping
from types import TracebackType
from typing import Any

import numpy as np

from uwlpd.errors import (
    CalibrationNotFoundError,
    ColorCodecError,
    CorruptDataError,
    LayoutError,
    MetadataError,
    TrialExistsError,
    TrialNotFoundError,
    WriteError,
)
from uwlpd.meta.base import check_id, validate_model
from uwlpd.meta.calibration import CalibrationMeta
from uwlpd.meta.color_codec import ColorCodec, parse_color_codec
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.meta.trial import RobotTrialMeta, SimTrialMeta, parse_trial_meta
from uwlpd.meta.version import FORMAT_VERSION
from uwlpd.store import layout
from uwlpd.store.backend import Backend, backend_class, detect_format
from uwlpd.store.catalog import catalog_attrs, catalog_rows, flatten_meta
from uwlpd.store.checks import array_problems
from uwlpd.store.frames import with_frame_index
from uwlpd.store.lock import DatasetLock, acquire_lock
from uwlpd.store.opening import check_color_codec, open_backend, read_color_codec, read_info
from uwlpd.store.remote import StorageOptions, options_dict, storage_access

AnyMeta = RobotTrialMeta | SimTrialMeta


class DatasetWriter:
    """Adds trials and calibrations to a dataset.

    Zarr makes each trial visible as soon as :meth:`add_trial` returns. HDF5 writes a
    temporary copy of the file and replaces the original on :meth:`close`; leaving the
    ``with`` block with an exception discards the whole session.

    Use :meth:`create` for a new dataset and :meth:`open` to add to an existing one. Both take
    the dataset's lock (:mod:`uwlpd.store.lock`) and hold it until :meth:`close` or
    :meth:`abort`: one writing process at a time; a second fails at once with
    :class:`~uwlpd.errors.DatasetLockedError`, or waits up to ``wait_s``.
    """

    def __init__(self, backend: Backend, info: DatasetInfo, lock: DatasetLock | None = None) -> None:
        self.backend = backend
        self._info = info
        self._closed = False
        self._lock = lock
        self._color_codec = read_color_codec(backend)
        check_color_codec(self._color_codec, backend.name, backend.url)

    # -- construction -----------------------------------------------------------------

    @classmethod
    def create(
        cls, url: str | os.PathLike[str], info: DatasetInfo | Mapping[str, Any], *,
        format: str | None = None, overwrite: bool = False, wait_s: float = 0.0, lock_token: str | None = None,
        color_codec: ColorCodec | str | None = None, storage_options: StorageOptions | None = None,
    ) -> DatasetWriter:
        """Create a new dataset at ``url`` (``format`` from the suffix if not given).

        ``wait_s``: how long to wait for another writer's lock, s. ``lock_token``: join the
        lock a run already holds (its worker processes) instead of taking it. ``color_codec``:
        how every trial's color is stored (``"jpeg:95"``; default lossless; HDF5: lossless only).
        ``storage_options``: of the URL's fsspec file system (:mod:`uwlpd.store.remote`).

        Raises:
            ColorCodecError: a malformed codec spec, or one the format cannot hold.
            StorageAccessError: the store refused access or could not be reached (names the URL).
        """
        url = os.fspath(url)
        info = info if isinstance(info, DatasetInfo) else validate_model(DatasetInfo, info, "DatasetInfo")
        if not info.created:
            info = info.model_copy(update={"created": _now()})
        kind = format or detect_format(url, for_create=True)
        codec = parse_color_codec(color_codec)
        check_color_codec(codec, kind, url)
        check_store_codec(codec)
        root = {layout.FORMAT_ATTR: FORMAT_VERSION, layout.INFO_ATTR: info.model_dump(mode="json")}
        if codec.kind != "lossless":  # a lossless dataset's root is as it was before format 1.4
            root[layout.COLOR_CODEC_ATTR] = str(codec)
        options = options_dict(storage_options)
        lock = acquire_lock(url, wait_s=wait_s, token=lock_token, storage_options=options)
        try:
            with storage_access(url):
                backend = backend_class(kind).create(url, root, overwrite=overwrite, storage_options=options)
                for group in (layout.TRIALS, layout.CALIBRATIONS):
                    backend.set_group_attrs(group, {})
                backend.set_group_attrs(layout.CATALOG, catalog_attrs([]))
        except BaseException:
            lock.release()
            raise
        return cls(backend, info, lock)

    @classmethod
    def open(cls, url: str | os.PathLike[str], *, wait_s: float = 0.0, lock_token: str | None = None,
             storage_options: StorageOptions | None = None) -> DatasetWriter:
        """Open an existing dataset to add to it (``wait_s``, ``lock_token``, ``storage_options``:
        as for :meth:`create`)."""
        url = os.fspath(url)
        options = options_dict(storage_options)
        lock = acquire_lock(url, wait_s=wait_s, token=lock_token, storage_options=options)
        try:
            backend = open_backend(url, read_only=False, storage_options=options)
            return cls(backend, read_info(backend), lock)
        except BaseException:
            lock.release()
            raise

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def close(self) -> None:
        """Make everything written durable and release the dataset."""
        if not self._closed:
            self._closed = True
            try:
                self.backend.commit()
                self.backend.close()
            finally:
                self._release()

    def abort(self) -> None:
        """Discard what has not been made durable (all of an HDF5 session) and release."""
        if not self._closed:
            self._closed = True
            try:
                self.backend.abort()
                self.backend.close()
            finally:
                self._release()

    def _release(self) -> None:
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    # -- dataset info -----------------------------------------------------------------

    @property
    def info(self) -> DatasetInfo:
        """The dataset's :class:`DatasetInfo`."""
        return self._info

    @property
    def color_codec(self) -> ColorCodec:
        """How this dataset stores color (chosen when it was created)."""
        return self._color_codec

    def set_info(self, info: DatasetInfo) -> None:
        """Replace the dataset's info (for example to bump its content version)."""
        attrs = self.backend.root_attrs()
        attrs[layout.INFO_ATTR] = info.model_dump(mode="json")
        self.backend.set_root_attrs(attrs)
        self._info = info

    # -- trials -----------------------------------------------------------------------

    def add_trial(
        self,
        meta: AnyMeta | Mapping[str, Any],
        arrays: Mapping[str, Any],
        *,
        array_attrs: Mapping[str, Mapping[str, Any]] | None = None,
        overwrite: bool = False,
    ) -> AnyMeta:
        """Write one trial; it becomes visible only when complete.

        Args:
            meta: TrialMeta (a model or a mapping, validated against the dataset vocabulary).
            arrays: name (``"color"``, ``"labels/liquid"``, ...) -> numpy array or any array
                with ``shape``, ``dtype`` and slicing (read ``SHARD_FRAMES`` frames at a time);
                optionally the sync step's per-frame residuals (:data:`uwlpd.store.frames.SYNC_INPUTS`),
                which go into the trial's frame index (:mod:`uwlpd.store.frames`, computed here).
            array_attrs: extra attributes per array (e.g. a thermal camera's model). The thermal
                array's radiometry attributes come from ``meta.thermal_radiometry``; given ones
                must agree with it.
            overwrite: replace a trial with the same id instead of raising.

        Returns:
            The validated TrialMeta.

        Raises:
            MetadataError: bad metadata. LayoutError: arrays do not fit the layout.
            TrialExistsError: the trial exists and ``overwrite`` is false.
            WriteError: storage failed; the dataset is as it was.
        """
        trial = parse_trial_meta(meta, self._info.vocabulary)
        tid = trial.trial_id
        arrays = with_frame_index(trial, arrays)
        problems = array_problems(tid, trial.domain, arrays)
        problems += _time_problems(tid, arrays.get("time_ns"))
        if problems:
            raise LayoutError("\n".join(problems))
        exists = tid in self._trial_names()
        if exists and not overwrite:
            raise TrialExistsError(f"trial {tid!r} is already in {self.backend.url} (replacing it must be asked for)")
        trial = self._with_codec_provenance(trial) if "color" in arrays else trial
        attrs = trial.model_dump(mode="json")
        extra = dict(array_attrs or {})
        if "color" in arrays:
            extra["color"] = self._color_attrs(extra.get("color", {}))
        if "thermal" in arrays:
            profile = trial.thermal_radiometry if isinstance(trial, RobotTrialMeta) else None
            extra["thermal"] = layout.thermal_array_attrs(tid, profile, extra.get("thermal", {}))
        self._write_group(layout.TRIALS, tid, attrs, arrays, self._trial_specs(), extra,
                          overwrite, before_commit=(lambda: self._drop_catalog_row(tid)) if exists else None)
        self._put_catalog_row(trial)
        return trial

    def add_derived(self, trial_id: str, name: str, array: Any, *,
                    attrs: Mapping[str, Any] | None = None) -> None:
        """Add a derived array (``cache/...``) to a committed trial, or replace the one of that name.

        Only the new array is written: it is staged, then the trial's commit record is rewritten to
        list it, and the trial's other arrays and metadata are left as they are. The change is
        atomic: until it is committed readers see the trial as it was, and a failure or a crash
        part way leaves the trial unchanged (what was staged is removed, by :meth:`abort` or by the
        next writer). Object stores, which cannot rename, rewrite the trial whole instead.

        Args:
            trial_id: a committed trial.
            name: ``cache/<name>``.
            array: (T, ...) numpy array or any array with ``shape``, ``dtype`` and slicing (read
                ``SHARD_FRAMES`` frames at a time); T is the trial's frame count.
            attrs: the array's attributes.

        Raises:
            TrialNotFoundError: no committed trial ``trial_id``.
            LayoutError: ``name`` is not under ``cache/``, or the array has not one row per frame.
            WriteError: storage failed; the trial is as it was.
        """
        path = layout.trial_path(trial_id)
        if trial_id not in self.trial_ids():
            raise TrialNotFoundError(f"no trial {trial_id!r} in {self.backend.url}")
        if not name.startswith(layout.CACHE_PREFIX) or name == layout.CACHE_PREFIX:
            raise LayoutError(f"trial {trial_id!r}: a derived array is named {layout.CACHE_PREFIX}<name>, not {name!r}")
        frames = self.backend.arrays(path)["time_ns"].shape[0]
        shape = tuple(int(s) for s in array.shape)
        if not shape or shape[0] != frames:
            raise LayoutError(f"trial {trial_id!r}: {name} must have one row per frame ({frames}), its shape is "
                              f"{shape}")
        try:
            group = self.backend.begin_update(layout.TRIALS, trial_id)
        except NotImplementedError:
            self._rewrite_with(trial_id, name, array, attrs or {})
            return
        try:
            spec = _cache_spec(name, array)
            _copy_blocks(array, group.create_array(spec, shape, {**spec.default_attrs(), **(attrs or {})}), shape)
            group.commit(self.backend.group_attrs(path) or {})
        except BaseException as exc:
            group.abort()
            if not isinstance(exc, Exception):
                raise
            raise WriteError(f"adding {name} to trial {trial_id!r} in {self.backend.url} failed: {exc}") from exc

    def _trial_specs(self) -> dict[str, layout.ArraySpec]:
        """The trial arrays' specs, color with this dataset's codec."""
        if self._color_codec.kind == "lossless":
            return layout.TRIAL_ARRAYS
        color = dataclasses.replace(layout.TRIAL_ARRAYS["color"], image_codec=self._color_codec)
        return {**layout.TRIAL_ARRAYS, "color": color}

    def _color_attrs(self, given: Mapping[str, Any]) -> dict[str, Any]:
        """The color array's attributes: ``given`` with ``color_codec`` set to this dataset's (lossy
        or not, the attribute says how the stored pixels were made; lossless arrays have none)."""
        out = {k: v for k, v in given.items() if k != layout.COLOR_CODEC_ATTR}
        if self._color_codec.kind != "lossless":
            out[layout.COLOR_CODEC_ATTR] = str(self._color_codec)
        return out

    def _with_codec_provenance(self, trial: AnyMeta) -> AnyMeta:
        """``trial`` with its provenance's ``color_codec`` set to this dataset's codec (left absent
        for lossless color unless it was there, so lossless trials keep their metadata)."""
        provenance = trial.provenance
        if provenance is None or (self._color_codec.kind == "lossless" and provenance.color_codec is None):
            return trial
        updated = provenance.model_copy(update={"color_codec": str(self._color_codec)})
        return trial.model_copy(update={"provenance": updated})

    def _rewrite_with(self, trial_id: str, name: str, array: Any, attrs: Mapping[str, Any]) -> None:
        """Rewrite a trial whole with ``name`` added (backends that cannot update a group)."""
        handles = {n: h for n, h in self.backend.arrays(layout.trial_path(trial_id)).items() if n != name}
        extra = {n: h.attrs for n, h in handles.items()}
        self.add_trial(self._stored_meta(trial_id), {**handles, name: array},
                       array_attrs={**extra, name: dict(attrs)}, overwrite=True)

    def delete_trial(self, trial_id: str) -> None:
        """Remove a trial and its catalog row."""
        check_id(trial_id)
        self._drop_catalog_row(trial_id)
        self.backend.delete_group(layout.trial_path(trial_id))

    def _trial_names(self) -> set[str]:
        return {n for n in self.backend.children(layout.TRIALS) if not layout.is_hidden(n)}

    def trial_ids(self) -> list[str]:
        """Ids of the committed trials, sorted."""
        return self.backend.complete_children(layout.TRIALS)

    def remove_staging(self) -> list[str]:
        """Remove the groups of interrupted writes (``trials/.partial-*``, ``.trash-*``, the same
        under ``calibrations/``) of this dataset, whose lock this writer holds. Returns their paths."""
        return [f"{group}/{name}" for group in (layout.TRIALS, layout.CALIBRATIONS)
                for name in self.backend.remove_staging(group)]

    def rebuild_catalog(self) -> int:
        """Store the catalog built afresh from every committed trial's metadata; returns its rows."""
        rows = [flatten_meta(self._stored_meta(t)) for t in self.trial_ids()]
        self.set_catalog(rows)
        return len(rows)

    # -- calibrations -----------------------------------------------------------------

    def add_calibration(
        self, meta: CalibrationMeta | Mapping[str, Any], points_color: np.ndarray | None,
        points_thermal: np.ndarray | None, *, overwrite: bool = False,
    ) -> CalibrationMeta:
        """Write a calibration with its corresponding corner sets ((N, 2) float32, px; ``None``:
        a calibration whose corners were not kept, stored as (0, 2))."""
        cal = meta if isinstance(meta, CalibrationMeta) else validate_model(CalibrationMeta, meta, "CalibrationMeta")
        cid = cal.calibration_id
        pc = np.asarray(np.zeros((0, 2)) if points_color is None else points_color, dtype=np.float32)
        pt = np.asarray(np.zeros((0, 2)) if points_thermal is None else points_thermal, dtype=np.float32)
        if pc.ndim != 2 or pc.shape[1] != 2 or pc.shape != pt.shape:
            raise LayoutError(
                f"calibration {cid!r}: points_color {pc.shape} and points_thermal {pt.shape} must both "
                "be (N, 2) with the same N"
            )
        names = self.backend.children(layout.CALIBRATIONS)
        if cid in names and not overwrite:
            raise TrialExistsError(f"calibration {cid!r} is already in {self.backend.url} "
                                   "(replacing it must be asked for)")
        self._write_group(layout.CALIBRATIONS, cid, cal.model_dump(mode="json"),
                          {"points_color": pc, "points_thermal": pt}, layout.CALIBRATION_ARRAYS, {},
                          overwrite, before_commit=None)
        return cal

    def has_calibration(self, calibration_id: str) -> bool:
        """Whether the calibration is in the dataset."""
        return calibration_id in self.backend.children(layout.CALIBRATIONS)

    def require_calibration(self, calibration_id: str) -> None:
        """Raise :class:`CalibrationNotFoundError` unless the calibration is in the dataset."""
        if calibration_id not in self.backend.children(layout.CALIBRATIONS):
            raise CalibrationNotFoundError(f"no calibration {calibration_id!r} in {self.backend.url}")

    # -- internals --------------------------------------------------------------------

    def _write_group(
        self, parent: str, name: str, attrs: dict[str, Any], arrays: Mapping[str, Any],
        specs: Mapping[str, layout.ArraySpec], extra_attrs: Mapping[str, Mapping[str, Any]],
        overwrite: bool, before_commit: Any,
    ) -> None:
        writer = self.backend.begin_group(parent, name, overwrite)
        try:
            for array_name, source in arrays.items():
                spec = specs.get(array_name) or _cache_spec(array_name, source)
                shape = tuple(int(s) for s in source.shape)
                target = writer.create_array(
                    spec, shape, {**spec.default_attrs(), **extra_attrs.get(array_name, {})}
                )
                if spec.image_codec is not None and spec.image_codec.lossy and _copy_stored(source, target):
                    continue  # the same lossy frames, not decoded and encoded again
                _copy_blocks(source, target, shape)
            if before_commit is not None:
                before_commit()
            writer.commit(attrs)
        except BaseException as exc:
            writer.abort()
            if isinstance(exc, (MetadataError, LayoutError)) or not isinstance(exc, Exception):
                raise
            raise WriteError(f"writing {parent}/{name} in {self.backend.url} failed: {exc}") from exc

    def _catalog_rows(self) -> list[dict[str, Any]]:
        """The stored rows; a damaged catalog is rebuilt from the trials' metadata."""
        try:
            rows = catalog_rows(self.backend.group_attrs(layout.CATALOG) or {}, self.backend.metadata_location(
                layout.CATALOG))
        except CorruptDataError:
            rows = None
        if rows is None:
            rows = [flatten_meta(self._stored_meta(t)) for t in sorted(self._trial_names())]
        return rows

    def _stored_meta(self, trial_id: str) -> AnyMeta:
        attrs = layout.meta_attrs(self.backend.group_attrs(layout.trial_path(trial_id)) or {})
        return parse_trial_meta(attrs, self._info.vocabulary)

    def _put_catalog_row(self, trial: AnyMeta) -> None:
        rows = [r for r in self._catalog_rows() if r.get("trial_id") != trial.trial_id]
        rows.append(flatten_meta(trial))
        self.set_catalog(rows)

    def _drop_catalog_row(self, trial_id: str) -> None:
        rows = [r for r in self._catalog_rows() if r.get("trial_id") != trial_id]
        self.set_catalog(rows)

    def set_catalog(self, rows: list[dict[str, Any]]) -> None:
        """Store the catalog ``rows`` with their checksum."""
        self.backend.set_group_attrs(layout.CATALOG, catalog_attrs(rows))


def check_store_codec(codec: ColorCodec) -> None:
    """Refuse a color codec that is not a store codec (``video`` is the benchmark's point of comparison).

    Raises:
        ColorCodecError: ``codec`` is ``video``.
    """
    if codec.kind == "video":
        raise ColorCodecError(
            f"color codec {codec}: video is measured by tools/bench_color.py as the point of comparison, not "
            "stored in datasets (a random frame decodes ~3x slower than jpeg); use jpeg[:Q] or jpegxl[:lossless|Q]")


def _copy_stored(source: Any, target: Any) -> bool:
    """Copy a lossy color array's stored bytes when the source stores them exactly as the target will."""
    copy = getattr(target, "copy_stored", None)
    return bool(copy(source)) if copy is not None else False


def _copy_blocks(source: Any, target: Any, shape: tuple[int, ...]) -> None:
    if not shape or shape[0] == 0:
        return
    step = layout.SHARD_FRAMES
    for start in range(0, shape[0], step):
        target[start:start + step] = np.ascontiguousarray(source[start:start + step])


def _cache_spec(name: str, source: Any) -> layout.ArraySpec:
    dims: tuple[str | int, ...] = ("T", *(f"d{i}" for i in range(1, len(source.shape))))
    leaf = name.rsplit("/", 1)[-1]  # axes of their own: derived arrays of other shapes never clash
    names = ("frame", *(f"{leaf}_{i}" for i in range(1, len(source.shape))))
    return layout.ArraySpec(name, np.dtype(source.dtype), dims, None, layout.WORDS,
                            description="derived data (cache)", names=names)


def _time_problems(trial_id: str, time_ns: Any) -> list[str]:
    if time_ns is None or np.dtype(time_ns.dtype) != np.int64 or len(time_ns.shape) != 1:
        return []
    values = np.asarray(time_ns[:])
    if values.size > 1 and bool(np.any(np.diff(values) <= 0)):
        return [f"trial {trial_id!r}: time_ns must be strictly increasing"]
    return []


def _now() -> str:
    return dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
