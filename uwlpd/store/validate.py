"""``uwlpd validate``: check a dataset's layout, dtypes, shapes and attributes."""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uwlpd.errors import DatasetNotFoundError, UwlpdError
from uwlpd.meta.base import validate_model
from uwlpd.meta.calibration import CalibrationMeta
from uwlpd.meta.radiometry import ThermalRadiometry
from uwlpd.store import layout
from uwlpd.store.backend import ArrayHandle
from uwlpd.store.catalog import catalog_rows, flatten_meta
from uwlpd.store.commit import check_record
from uwlpd.store.dataset import AnyMeta, Dataset, Trial, open_dataset
from uwlpd.store.frames import index_problems
from uwlpd.store.leftovers import find_leftovers


@dataclass
class Report:
    """What ``validate`` found. ``problems`` make a dataset invalid; ``warnings`` do not."""

    url: str
    problems: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    trials: int = 0
    calibrations: int = 0
    unrecorded: int = 0
    unindexed: int = 0

    @property
    def ok(self) -> bool:
        return not self.problems


def validate_dataset(url: str, *, deep: bool = False, storage_options: Mapping[str, Any] | None = None) -> Report:
    """Check everything in the dataset at ``url`` against format v1 and the metadata schemas.

    Every committed trial and calibration is checked against its commit record (format 1.3):
    each stored file present with its size and crc32c (local Zarr; HDF5: chunk counts and
    bytes), its metadata's crc32c, its arrays' shapes and dtypes; the catalog against its
    checksum and the trials' metadata; each trial's frame index against its stamps. ``deep`` also reads and
    checks every chunk and recomputes each frame index from the labels.

    Opening errors (not a dataset, newer format major, bad DatasetInfo) are raised as the
    usual typed errors; everything found after that is collected in the :class:`Report`.
    ``storage_options``: of a remote URL's fsspec file system (:mod:`uwlpd.store.remote`).
    """
    try:
        ds = open_dataset(url, storage_options=storage_options)
    except DatasetNotFoundError as exc:
        left = find_leftovers(url)
        if left:
            raise DatasetNotFoundError(f"{exc}; an interrupted write left {', '.join(left)} (incomplete, not a "
                                       "dataset; the next writer removes it)") from None
        raise
    with ds:
        report = Report(url)
        metas: dict[str, AnyMeta] = {}
        _check_calibrations(ds, report, deep)
        _check_trials(ds, report, deep, metas)
        for group in (layout.TRIALS, layout.CALIBRATIONS):
            report.problems += [
                f"{group}/{name}: holds data but no metadata ({ds.backend.metadata_location(f'{group}/{name}')} is "
                "missing); it is not a readable group: restore the file or delete the directory"
                for name in ds.backend.stray_children(group)
            ]
        report.warnings += [f"{path}: left over from an interrupted write; the next writer removes it"
                            for path in find_leftovers(url)]
        if ds.backend.name != "zarr":
            report.warnings += [f"{layout.TRIALS}/{n}: left over from an interrupted write; safe to delete"
                                for n in ds.backend.children(layout.TRIALS) if layout.is_hidden(n)]
        _check_catalog(ds, report, metas)
        if report.unindexed:
            report.warnings.append(
                f"{report.unindexed} trial(s) have no frame index ({layout.FRAME_INDEX}, written before format 1.4): "
                "frame queries compute it from their labels on open, without sync residuals"
            )
        if report.unrecorded:
            report.warnings.append(
                f"{report.unrecorded} trial(s) or calibration(s) have no commit record (written before format 1.3): "
                "their files are not checked against one; --deep reads every chunk"
            )
        return report


def _check_group(ds: Dataset, path: str, where: str, report: Report, deep: bool) -> None:
    """The group's stored files and arrays against its commit record; with ``deep`` every chunk."""
    backend = ds.backend
    record = backend.commit_record(path)
    if record is None:
        report.unrecorded += 1
    else:
        report.problems += backend.check_group(path, deep)
        arrays = backend.arrays(path)
        report.problems += check_record(record, backend.group_attrs(path) or {}, arrays, where,
                                        backend.metadata_location(path))
    if deep:
        for name, array in backend.iter_arrays(path):
            report.problems += _read_all(where, name, array)


def _read_all(where: str, name: str, array: ArrayHandle) -> list[str]:
    shape = array.shape
    try:
        if not shape or shape[0] == 0:
            array[...]
        for start in range(0, shape[0] if shape else 0, layout.SHARD_FRAMES):
            array[start:start + layout.SHARD_FRAMES]
    except UwlpdError as exc:
        return [f"{where}: array {name!r}: {exc}"]
    return []


def _guarded(report: Report, where: str, check: Callable[[], None]) -> None:
    """Run one group's checks; whatever it raises becomes a problem naming the group."""
    try:
        check()
    except UwlpdError as exc:
        report.problems.append(str(exc))
    except (OSError, ValueError, KeyError, TypeError, RuntimeError) as exc:
        report.problems.append(f"{where} cannot be read ({type(exc).__name__}: {exc})")


def _check_calibrations(ds: Dataset, report: Report, deep: bool) -> None:
    for cid in ds.calibration_ids:
        where = f"calibration {cid!r}"
        _guarded(report, where, functools.partial(_check_calibration, ds, cid, where, report, deep))


def _check_calibration(ds: Dataset, cid: str, where: str, report: Report, deep: bool) -> None:
    path = layout.calibration_path(cid)
    _check_group(ds, path, where, report, deep)
    attrs = layout.meta_attrs(ds.backend.group_attrs(path) or {})
    meta = validate_model(CalibrationMeta, attrs, f"CalibrationMeta of calibration {cid!r}")
    if meta.calibration_id != cid:
        report.problems.append(f"calibration {cid!r}: its attrs say calibration_id {meta.calibration_id!r}")
    arrays = ds.backend.arrays(path)
    for name, spec in layout.CALIBRATION_ARRAYS.items():
        if name not in arrays:
            report.problems.append(f"calibration {cid!r}: array {name!r} is missing")
        elif arrays[name].dtype != spec.dtype or len(arrays[name].shape) != 2 or arrays[name].shape[1] != 2:
            report.problems.append(
                f"calibration {cid!r}: array {name!r} is {arrays[name].dtype} {arrays[name].shape}, "
                f"expected {spec.dtype} (N, 2)"
            )
        else:
            arrays[name][...]  # a damaged chunk is an error here, not zeros later
    report.calibrations += 1


def _check_trials(ds: Dataset, report: Report, deep: bool, metas: dict[str, AnyMeta]) -> None:
    for tid in ds.backend.children(layout.TRIALS):
        if layout.is_hidden(tid):
            continue
        where = f"trial {tid!r}"
        _guarded(report, where, functools.partial(_check_trial, ds, tid, where, report, deep, metas))


def _check_trial(ds: Dataset, tid: str, where: str, report: Report, deep: bool, metas: dict[str, AnyMeta]) -> None:
    if tid not in ds.trial_id_set:
        report.warnings.append(f"trial {tid!r} is incomplete (complete attr not set); readers skip it")
        return
    _check_group(ds, layout.trial_path(tid), where, report, deep)
    trial = ds.trial(tid)
    metas[tid] = trial.meta
    for name, array in trial.arrays.items():
        report.problems += _attr_problems(tid, name, array.handle)
    if "thermal" in trial.arrays:
        report.problems += _radiometry_problems(trial)
    report.problems += index_problems(trial.meta, trial.arrays, deep=deep)
    report.unindexed += layout.FRAME_INDEX not in trial.arrays
    cal = trial.meta.calibration_id
    if cal is not None and cal not in ds.calibration_ids:
        report.problems.append(f"trial {tid!r}: calibration_id {cal!r} is not in the dataset")
    if trial.meta.quality is not None and trial.meta.quality.frames != len(trial):
        report.problems.append(
            f"trial {tid!r}: quality.frames is {trial.meta.quality.frames} but it has {len(trial)} frames"
        )
    time = np.asarray(trial.time_ns[:])
    if time.size > 1 and bool(np.any(np.diff(time) <= 0)):
        report.problems.append(f"trial {tid!r}: time_ns is not strictly increasing")
    report.trials += 1


def _check_catalog(ds: Dataset, report: Report, metas: dict[str, AnyMeta]) -> None:
    """The catalog: intact (its crc32c), and each row what the trial's metadata gives."""
    where = ds.backend.metadata_location(layout.CATALOG)
    try:
        attrs = ds.backend.group_attrs(layout.CATALOG) or {}
        rows = catalog_rows(attrs, where)
    except UwlpdError as exc:
        report.problems.append(str(exc))
        return
    checked = layout.CATALOG_CRC_ATTR in attrs
    if rows is None and ds.format_version >= (1, 3):
        report.problems.append(f"{where}: the catalog is missing or unreadable; rebuild it (DatasetWriter.open(url)."
                               "rebuild_catalog())")
        return
    ids = {str(r.get("trial_id")) for r in rows or []}
    extra = sorted(ids - set(ds.trial_ids))
    if extra and checked:  # writers never leave rows of trials that are not there, crashed or not
        report.problems.append(f"{where}: the catalog lists trial(s) the dataset does not hold: {', '.join(extra)} "
                               "(replaced or edited); rebuild it")
    elif rows is None or sorted(ids) != ds.trial_ids:
        report.warnings.append("catalog is missing or stale; it is rebuilt on open")
    by_id = {str(r.get("trial_id")): r for r in rows or []}
    for tid, meta in sorted(metas.items()):
        row, expected = by_id.get(tid), flatten_meta(meta)
        if row is None:
            continue
        fields = sorted(k for k in set(row) | set(expected) if row.get(k) != expected.get(k))
        if fields:
            message = (f"{where}: the catalog row of trial {tid!r} differs from the trial's metadata in "
                       f"{', '.join(fields)}; queries would be wrong: rebuild the catalog "
                       "(DatasetWriter.open(url).rebuild_catalog())")
            (report.problems if checked else report.warnings).append(message)


def _attr_problems(trial_id: str, name: str, array: ArrayHandle) -> list[str]:
    spec = layout.TRIAL_ARRAYS.get(name)
    if spec is None:
        return []
    attrs = array.attrs
    problems = []
    if spec.units is not None and attrs.get("units") not in (spec.units, *layout.LEGACY_UNITS.get(name, ())):
        problems.append(
            f"trial {trial_id!r}: array {name!r} attribute units is {attrs.get('units')!r}, expected {spec.units!r}"
        )
    return problems


def _radiometry_problems(trial: Trial) -> list[str]:
    """The thermal array's radiometry attributes: readable, and those of the trial's profile."""
    where = f"trial {trial.id!r}: array 'thermal'"
    try:
        stored = trial.thermal_radiometry
    except UwlpdError as exc:
        return [str(exc)]
    attrs = trial.thermal.attrs
    if stored.has_temperature and attrs.get("units") != "degC":
        return [f"{where} attribute units is {attrs.get('units')!r}, expected 'degC' (linear radiometry)"]
    profile = getattr(trial.meta, "thermal_radiometry", None)
    if profile is not None and not _same_profile(profile, stored):
        return [f"{where} attributes describe {stored.describe()} but its thermal_radiometry is "
                f"{profile.describe()}"]
    return []


def _same_profile(a: ThermalRadiometry, b: ThermalRadiometry) -> bool:
    if a.kind != b.kind:
        return False
    if a.scale_k_per_count is None or b.scale_k_per_count is None:
        return True
    return bool(np.isclose(a.scale_k_per_count, b.scale_k_per_count, rtol=1e-9, atol=0)
                and np.isclose(a.offset_k or 0.0, b.offset_k or 0.0, rtol=0, atol=1e-6))
