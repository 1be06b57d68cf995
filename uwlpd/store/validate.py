"""``uwlpd validate``: check a dataset's layout, dtypes, shapes and attributes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uwlpd.errors import UwlpdError
from uwlpd.meta.base import validate_model
from uwlpd.meta.calibration import CalibrationMeta
from uwlpd.meta.radiometry import ThermalRadiometry
from uwlpd.store import layout
from uwlpd.store.backend import ArrayHandle
from uwlpd.store.dataset import Dataset, Trial, open_dataset


@dataclass
class Report:
    """What ``validate`` found. ``problems`` make a dataset invalid; ``warnings`` do not."""

    url: str
    problems: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    trials: int = 0
    calibrations: int = 0

    @property
    def ok(self) -> bool:
        return not self.problems


def validate_dataset(url: str) -> Report:
    """Check everything in the dataset at ``url`` against format v1 and the metadata schemas.

    Opening errors (not a dataset, newer format major, bad DatasetInfo) are raised as the
    usual typed errors; everything found after that is collected in the :class:`Report`.
    """
    with open_dataset(url) as ds:
        report = Report(url)
        _check_calibrations(ds, report)
        _check_trials(ds, report)
        hidden = [n for n in ds.backend.children(layout.TRIALS) if layout.is_hidden(n)]
        report.warnings += [f"{layout.TRIALS}/{n}: left over from an interrupted write; safe to delete"
                            for n in hidden]
        if not ds.catalog_is_current():
            report.warnings.append("catalog is missing or stale; it is rebuilt on open")
        return report


def _check_calibrations(ds: Dataset, report: Report) -> None:
    for cid in ds.calibration_ids:
        path = layout.calibration_path(cid)
        attrs = {k: v for k, v in (ds.backend.group_attrs(path) or {}).items() if k != layout.COMPLETE_ATTR}
        try:
            meta = validate_model(CalibrationMeta, attrs, f"CalibrationMeta of calibration {cid!r}")
        except UwlpdError as exc:
            report.problems.append(str(exc))
            continue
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
        report.calibrations += 1


def _check_trials(ds: Dataset, report: Report) -> None:
    for tid in ds.backend.children(layout.TRIALS):
        if layout.is_hidden(tid):
            continue
        if tid not in ds.trial_id_set:
            report.warnings.append(f"trial {tid!r} is incomplete (complete attr not set); readers skip it")
            continue
        try:
            trial = ds.trial(tid)
        except UwlpdError as exc:
            report.problems.append(str(exc))
            continue
        for name, array in trial.arrays.items():
            report.problems += _attr_problems(tid, name, array.handle)
        if "thermal" in trial.arrays:
            report.problems += _radiometry_problems(trial)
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


def _attr_problems(trial_id: str, name: str, array: ArrayHandle) -> list[str]:
    spec = layout.TRIAL_ARRAYS.get(name)
    if spec is None:
        return []
    attrs = array.attrs
    problems = []
    if spec.units is not None and attrs.get("units") != spec.units:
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
