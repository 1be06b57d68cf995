"""The batch job: many recordings -> one dataset, in local processes or on a Dask cluster.

Each task gets a recording path, converts it and writes its own trial (a trial is the unit of
atomicity); only a small :class:`TrialOutcome` travels back. The catalog, updated by each
writer, is rebuilt once at the end so concurrent writers cannot leave it stale.
"""

from __future__ import annotations

import os
import shutil
import time
import traceback
import uuid
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field

import fsspec

from uwlpd.calib.calibrate import load_calibration
from uwlpd.errors import IngestError, UwlpdError
from uwlpd.groundtruth import GroundTruthParams
from uwlpd.ingest.trial import convert_recording
from uwlpd.ingest.workers import WorkerDied, run_in_processes
from uwlpd.meta.calibration import Calibration, CalibrationMeta
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.meta.radiometry import ThermalRadiometry
from uwlpd.recordings.base import read_sidecar
from uwlpd.recordings.compressed import DEFAULT_MAX_IMAGE_PIXELS
from uwlpd.store import layout
from uwlpd.store.backend import backend_class, detect_format
from uwlpd.store.dataset import open_dataset
from uwlpd.store.lock import acquire_lock
from uwlpd.store.writer import DatasetWriter


@dataclass(frozen=True)
class TrialOutcome:
    """What one task reports back."""

    recording: str
    trial_id: str | None
    status: str  # "written", "skipped", "failed"
    error: str = ""
    frames: int = 0
    seconds: float = 0.0
    timings_s: dict[str, float] = field(default_factory=dict)


@dataclass
class IngestReport:
    """The outcome of every recording of a run."""

    dataset: str
    outcomes: list[TrialOutcome] = field(default_factory=list)

    @property
    def failed(self) -> list[TrialOutcome]:
        return [o for o in self.outcomes if o.status == "failed"]

    @property
    def written(self) -> list[TrialOutcome]:
        return [o for o in self.outcomes if o.status == "written"]

    def summary(self) -> str:
        """One line per failed recording after a count of each outcome."""
        counts = {s: sum(o.status == s for o in self.outcomes) for s in ("written", "skipped", "failed")}
        lines = [f"{self.dataset}: " + ", ".join(f"{n} {s}" for s, n in counts.items())]
        lines += [f"  FAILED {o.recording}: {o.error}" for o in self.failed]
        return "\n".join(lines)


@dataclass(frozen=True)
class IngestOptions:
    """Options of :func:`ingest` (the ``uwlpd ingest`` flags)."""

    format: str | None = None
    workers: int = 1
    scheduler: str | None = None
    keep_going: bool = False
    resume: bool = False
    overwrite: bool = False
    params: GroundTruthParams = field(default_factory=GroundTruthParams)
    info: DatasetInfo | None = None
    topics: dict[str, str | None] = field(default_factory=dict)
    thermal_radiometry: ThermalRadiometry | None = None
    """Overrides every recording's trial.yaml ``thermal_radiometry`` (``None``: theirs, else centikelvin)."""
    max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS
    """Decoded-size limit of compressed images, px (``--max-image-pixels``; see ``open_recording``)."""
    wait_s: float = 0.0
    """How long to wait for another writer of the dataset to finish, s (0: fail at once)."""


def ingest_one(path: str, dataset_url: str, calibration: CalibrationMeta, options: IngestOptions,
               lock_token: str | None = None) -> TrialOutcome:
    """Convert one recording and write its trial (runs in a worker).

    ``lock_token``: the token of the run's dataset lock, which the worker joins (it never takes
    the lock itself: the run that started it holds it).
    """
    start = time.perf_counter()
    try:
        with DatasetWriter.open(dataset_url, lock_token=lock_token) as writer:
            converted = convert_recording(path, calibration, options.params, vocabulary=writer.info.vocabulary,
                                          topics=options.topics, radiometry=options.thermal_radiometry,
                                          max_image_pixels=options.max_image_pixels)
            write_start = time.perf_counter()
            writer.add_trial(converted.meta, converted.arrays, overwrite=options.overwrite)
        timings = {**converted.timings_s, "write": time.perf_counter() - write_start}
        return TrialOutcome(path, converted.meta.trial_id, "written", frames=len(converted.arrays["time_ns"]),
                            seconds=time.perf_counter() - start, timings_s=timings)
    except UwlpdError as exc:
        return TrialOutcome(path, _sidecar_id(path), "failed", f"{type(exc).__name__}: {exc}",
                            seconds=time.perf_counter() - start)
    except Exception as exc:
        detail = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return TrialOutcome(path, _sidecar_id(path), "failed", f"unexpected error: {detail}",
                            seconds=time.perf_counter() - start)


def _sidecar_id(path: str) -> str | None:
    try:
        sidecar = read_sidecar(path)
    except UwlpdError:
        return None
    value = (sidecar or {}).get("trial_id")
    return str(value) if value is not None else None


def ingest(
    recordings: Iterable[str], calibration_path: str, dataset_url: str, options: IngestOptions | None = None,
    progress: Callable[[TrialOutcome], None] | None = None,
) -> IngestReport:
    """Convert recordings into the dataset at ``dataset_url`` (created if needed).

    Raises:
        IngestError: some recordings failed (after all ran with ``keep_going``, else after the
            first failure and the tasks already running); the report is in ``.report``.
    """
    options = options or IngestOptions()
    paths = [os.fspath(p) for p in recordings]
    calibration = load_calibration(calibration_path)
    kind = options.format or detect_format(dataset_url, for_create=True)
    with acquire_lock(dataset_url, wait_s=options.wait_s) as lock:
        if kind == "hdf5":
            return _ingest_via_zarr(paths, calibration_path, dataset_url, options, progress)
        return _ingest_locked(paths, calibration, dataset_url, kind, options, progress, lock.token)


def _ingest_locked(paths: list[str], calibration: Calibration, dataset_url: str, kind: str, options: IngestOptions,
                   progress: Callable[[TrialOutcome], None] | None, token: str) -> IngestReport:
    created = not backend_class(kind).exists(dataset_url)
    _prepare(dataset_url, kind, calibration, options)
    todo, report = _plan(paths, dataset_url, options)
    for outcome in _run(todo, dataset_url, calibration.meta, options, token):
        report.outcomes.append(outcome)
        if progress is not None:
            progress(outcome)
        if outcome.status == "failed" and not options.keep_going:
            break
    with open_dataset(dataset_url, mode="a") as ds:
        empty = not ds.trial_ids
        ds.rebuild_catalog()
    if report.failed:
        if created and empty:
            _remove_dataset(dataset_url)  # nothing was ingested: leave nothing behind
        error = IngestError(report.summary())
        error.report = report  # type: ignore[attr-defined]
        raise error
    return report


def _remove_dataset(url: str) -> None:
    fs, path = fsspec.core.url_to_fs(url)
    if fs.exists(path):
        fs.rm(path, recursive=True)


def _prepare(url: str, kind: str, calibration: Calibration, options: IngestOptions) -> None:
    if not backend_class(kind).exists(url):
        info = options.info or DatasetInfo(name=os.path.splitext(os.path.basename(url.rstrip("/")))[0] or "uwlpd")
        DatasetWriter.create(url, info, format=kind).close()
    with DatasetWriter.open(url) as writer:
        if calibration.id not in writer.backend.children(layout.CALIBRATIONS):
            writer.add_calibration(calibration.meta, calibration.points_color, calibration.points_thermal)
        if options.resume:
            for name in writer.backend.children(layout.TRIALS):
                if name.startswith(layout.PARTIAL_PREFIX) or name.startswith(layout.TRASH_PREFIX):
                    writer.backend.delete_group(f"{layout.TRIALS}/{name}")


def _plan(paths: list[str], url: str, options: IngestOptions) -> tuple[list[str], IngestReport]:
    report = IngestReport(url)
    if not options.resume:
        return paths, report
    with open_dataset(url) as ds:
        done = ds.trial_id_set
    todo = []
    for path in paths:
        tid = _sidecar_id(path)
        if tid is not None and tid in done:
            report.outcomes.append(TrialOutcome(path, tid, "skipped"))
        else:
            todo.append(path)
    return todo, report


def _run(paths: list[str], url: str, meta: CalibrationMeta, options: IngestOptions,
         token: str) -> Iterator[TrialOutcome]:
    args = (url, meta, options, token)
    if options.scheduler:
        yield from _run_dask(paths, args, options.scheduler)
    elif options.workers <= 1 or len(paths) <= 1:
        for path in paths:
            yield ingest_one(path, *args)
    else:
        for path, result in run_in_processes(ingest_one, paths, args, options.workers):
            if isinstance(result, WorkerDied):  # killed (kill -9, out of memory): this trial only
                yield TrialOutcome(path, _sidecar_id(path), "failed", result.describe())
            else:
                yield result


def _run_dask(paths: list[str], args: tuple[object, ...], address: str) -> Iterator[TrialOutcome]:
    from uwlpd.errors import require

    distributed = require("distributed", "dask")
    client = distributed.Client(address)  # type: ignore[attr-defined]
    try:
        futures = [client.submit(ingest_one, p, *args, pure=False) for p in paths]
        try:
            for future in distributed.as_completed(futures):  # type: ignore[attr-defined]
                yield future.result()
        finally:
            client.cancel(futures)
    finally:
        client.close()


def _ingest_via_zarr(paths: list[str], calibration_path: str, url: str, options: IngestOptions,
                     progress: Callable[[TrialOutcome], None] | None) -> IngestReport:
    """HDF5 takes one writer: convert in parallel into a temporary Zarr store, then copy over."""
    from uwlpd.store.convert import copy_trials

    staging = layout.sibling(url, layout.STAGE_INFIX, uuid.uuid4().hex[:12])
    os.makedirs(staging)
    stage_url = os.path.join(staging, "stage.zarr")
    try:
        exists = os.path.exists(url)
        done: set[str] = set()
        if exists:
            with open_dataset(url) as ds:
                done = set(ds.trial_ids) if options.resume else set()
                info = ds.info
        else:
            info = options.info or DatasetInfo(name=os.path.splitext(os.path.basename(url))[0] or "uwlpd")
        todo = [p for p in paths if _sidecar_id(p) not in done]
        stage_options = IngestOptions(format="zarr", workers=options.workers, scheduler=options.scheduler,
                                      keep_going=options.keep_going, params=options.params, info=info,
                                      topics=options.topics, thermal_radiometry=options.thermal_radiometry,
                                      max_image_pixels=options.max_image_pixels)
        failure: IngestError | None = None
        try:
            report = ingest(todo, calibration_path, stage_url, stage_options, progress)
        except IngestError as exc:
            failure, report = exc, exc.report  # type: ignore[attr-defined]
        report.dataset = url
        report.outcomes += [TrialOutcome(p, _sidecar_id(p), "skipped") for p in paths if p not in todo]
        if exists or report.written:  # an ingest that wrote nothing creates no dataset
            writer = DatasetWriter.open(url) if exists else DatasetWriter.create(url, info, format="hdf5")
            with writer, open_dataset(stage_url) as stage:
                copy_trials(stage, writer, overwrite=options.overwrite)
        if failure is not None:
            raise failure
        return report
    finally:
        shutil.rmtree(staging, ignore_errors=True)
