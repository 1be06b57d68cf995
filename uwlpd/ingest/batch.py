"""The batch job: many sources -> one dataset, in local processes or on a Dask cluster.

:func:`ingest_sources` is the one ingest: robot recordings (:func:`ingest`) and simulated renders
(:func:`uwlpd.ingest.sim.ingest_sim`) are both sources (:mod:`uwlpd.ingest.sources`) written the
same way. Each task gets one source, converts it and writes its own trial (a trial is the unit
of atomicity); only a small :class:`TrialOutcome` travels back. The catalog, updated by each
writer, is rebuilt once at the end so concurrent writers cannot leave it stale.

``resume`` means one thing for every source: trials already in the dataset are skipped (and
reported so), and what interrupted writes left is removed first. Without ``resume`` or
``overwrite``, a source whose trial is already there fails.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import shutil
import time
import traceback
import uuid
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

from uwlpd.calib.calibrate import load_calibration
from uwlpd.errors import ColorCodecError, IngestError, TrialExistsError, UwlpdError
from uwlpd.groundtruth import GroundTruthParams
from uwlpd.ingest.sources import IngestReport, Source, TrialOutcome
from uwlpd.ingest.trial import RecordingSource
from uwlpd.ingest.workers import WorkerDied, run_in_processes
from uwlpd.meta.calibration import Calibration
from uwlpd.meta.color_codec import ColorCodec
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.meta.radiometry import ThermalRadiometry
from uwlpd.progress import Progress, ProgressTask
from uwlpd.recordings.compressed import DEFAULT_MAX_IMAGE_PIXELS
from uwlpd.store import layout
from uwlpd.store.backend import backend_class, detect_format
from uwlpd.store.dataset import open_dataset
from uwlpd.store.lock import acquire_lock
from uwlpd.store.opening import check_color_codec
from uwlpd.store.remote import storage_error, url_to_fs
from uwlpd.store.writer import DatasetWriter, check_store_codec

logger = logging.getLogger(__name__)

__all__ = ["IngestOptions", "IngestReport", "TrialOutcome", "ingest", "ingest_sources", "write_source"]

@dataclass(frozen=True)
class IngestOptions:
    """Options of an ingest (the ``uwlpd ingest`` / ``uwlpd ingest-sim`` flags).

    ``params``, ``topics``, ``thermal_radiometry`` and ``max_image_pixels`` are how robot
    recordings are converted (:func:`ingest` gives them to each recording's source); the rest
    apply to any source.
    """

    format: str | None = None
    workers: int = 1
    scheduler: str | None = None
    keep_going: bool = False
    resume: bool = False
    """Skip trials already in the dataset; remove what interrupted writes left first."""
    overwrite: bool = False
    params: GroundTruthParams = field(default_factory=GroundTruthParams)
    info: DatasetInfo | None = None
    """The DatasetInfo of a dataset the run creates (default: named after the output)."""
    topics: dict[str, str | None] = field(default_factory=dict)
    thermal_radiometry: ThermalRadiometry | None = None
    """Overrides every recording's trial.yaml ``thermal_radiometry`` (``None``: theirs, else centikelvin)."""
    max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS
    """Decoded-size limit of compressed images, px (``--max-image-pixels``; see ``open_recording``)."""
    wait_s: float = 0.0
    """How long to wait for another writer of the dataset to finish, s (0: fail at once)."""
    color_codec: ColorCodec | None = None
    """How a dataset the run creates stores color (``None``: lossless); a dataset that exists keeps its
    own codec, and naming another one is an error (``uwlpd convert --color-codec`` re-encodes)."""
    storage_options: dict[str, Any] = field(default_factory=dict, repr=False)
    """Of the dataset URL's fsspec file system (credentials, ``endpoint_url``; see
    :mod:`uwlpd.store.remote`). They travel to every worker (local processes and Dask workers)
    and are never logged or written into the dataset."""


def write_source(source: Source, dataset_url: str, options: IngestOptions,
                 lock_token: str | None = None) -> TrialOutcome:
    """Convert one source and write its trial (runs in a worker).

    ``lock_token``: the token of the run's dataset lock, which the worker joins (it never takes
    the lock itself: the run that started it holds it).
    """
    start = time.perf_counter()
    try:
        with DatasetWriter.open(dataset_url, lock_token=lock_token, storage_options=options.storage_options) as writer:
            converted = source.convert(writer.info.vocabulary)
            write_start = time.perf_counter()
            writer.add_trial(converted.meta, converted.arrays, array_attrs=converted.array_attrs,
                             overwrite=options.overwrite)
        timings = {**converted.timings_s, "write": time.perf_counter() - write_start}
        return TrialOutcome(source.name, converted.meta.trial_id, "written", frames=len(converted.arrays["time_ns"]),
                            seconds=time.perf_counter() - start, timings_s=timings)
    except UwlpdError as exc:
        error = _exists(source.trial_id(), dataset_url) if isinstance(exc, TrialExistsError) else exc
        return TrialOutcome(source.name, source.trial_id(), "failed", f"{type(exc).__name__}: {error}",
                            seconds=time.perf_counter() - start)
    except Exception as exc:
        typed = storage_error(exc, dataset_url)
        if typed is not None:
            return TrialOutcome(source.name, source.trial_id(), "failed", f"{type(typed).__name__}: {typed}",
                                seconds=time.perf_counter() - start)
        detail = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return TrialOutcome(source.name, source.trial_id(), "failed", f"unexpected error: {detail}",
                            seconds=time.perf_counter() - start)


def _exists(trial_id: str | None, url: str) -> str:
    return f"trial {trial_id!r} is already in {url}; pass --overwrite to replace it or --resume to skip it"


def ingest(
    recordings: Iterable[str], calibration_path: str, dataset_url: str, options: IngestOptions | None = None,
    progress: Progress | None = None,
) -> IngestReport:
    """Convert robot recordings into the dataset at ``dataset_url`` (created if needed), with the
    calibration at ``calibration_path`` (added to the dataset if it lacks it); ``progress`` as in
    :func:`ingest_sources`.

    Raises:
        IngestError: see :func:`ingest_sources`.
    """
    options = options or IngestOptions()
    calibration = load_calibration(calibration_path)
    sources = [RecordingSource(absolute(p), calibration.meta, options.params, options.topics,
                               options.thermal_radiometry, options.max_image_pixels) for p in recordings]
    return ingest_sources(sources, dataset_url, options, progress, calibrations=[calibration])


def ingest_sources(
    sources: Sequence[Source], dataset_url: str, options: IngestOptions | None = None,
    progress: Progress | None = None, calibrations: Sequence[Calibration] = (),
) -> IngestReport:
    """Write one trial per source into the dataset at ``dataset_url`` (created if needed).

    The dataset's lock is held for the run (``options.wait_s``); ``calibrations`` the dataset
    lacks are added first. An HDF5 dataset takes one writer, so its sources are converted in
    parallel into a Zarr staging store beside it, then copied over in one session.

    A local ``dataset_url`` is made absolute first: workers (Dask workers above all) may run in
    another working directory. ``options.storage_options`` reach every worker.

    ``progress`` gets an ``"ingest"`` task in trials (``total``: the sources): one event per source
    once it is written, skipped or failed, naming its trial (the source where the trial id is not
    known), with its :class:`TrialOutcome` as ``info["outcome"]`` and its status (``"written"``,
    ``"skipped"``, ``"failed"``) as ``info["status"]``. Events come from the calling process.

    Raises:
        IngestError: some sources failed (after all ran with ``keep_going``, else after the
            first failure and the tasks already running); the report is in ``.report``.
        StorageAccessError: the dataset's store refused access or could not be reached.
    """
    options = options or IngestOptions()
    counter = ProgressTask(progress, "ingest", len(sources), "trial")
    return _ingest(list(sources), dataset_url, options, counter, calibrations)


def _ingest(sources: list[Source], dataset_url: str, options: IngestOptions, counter: ProgressTask,
            calibrations: Sequence[Calibration]) -> IngestReport:
    """:func:`ingest_sources`, reporting to ``counter``."""
    dataset_url = absolute(dataset_url)
    kind = options.format or detect_format(dataset_url, for_create=True)
    if options.color_codec is not None:
        check_color_codec(options.color_codec, kind, dataset_url)
        check_store_codec(options.color_codec)
    with acquire_lock(dataset_url, wait_s=options.wait_s, storage_options=options.storage_options) as lock:
        if kind == "hdf5":
            return _ingest_via_zarr(sources, dataset_url, options, counter, calibrations)
        return _ingest_locked(sources, dataset_url, kind, options, counter, calibrations, lock.token)


def _ingest_locked(sources: list[Source], dataset_url: str, kind: str, options: IngestOptions,
                   counter: ProgressTask, calibrations: Sequence[Calibration], token: str) -> IngestReport:
    created = not _exists_at(dataset_url, kind, options)
    done = _prepare(dataset_url, kind, calibrations, options)
    todo, report = _plan(sources, done, dataset_url, options)
    for outcome in report.outcomes:
        _report(counter, outcome)
    logger.info("ingest into %s: %d to write, %d already there or refused", dataset_url, len(todo),
                len(report.outcomes))
    for outcome in _run(todo, dataset_url, options, token):
        report.outcomes.append(outcome)
        _log_outcome(outcome)
        _report(counter, outcome)
        if outcome.status == "failed" and not options.keep_going:
            break
    with DatasetWriter.open(dataset_url, lock_token=token, storage_options=options.storage_options) as writer:
        empty = not writer.trial_ids()
        writer.rebuild_catalog()
    if report.failed:
        if created and empty:
            _remove_dataset(dataset_url, options.storage_options)  # nothing was ingested: leave nothing behind
        raise _failure(report)
    return report


def _report(counter: ProgressTask, outcome: TrialOutcome) -> None:
    counter.advance(item=outcome.trial_id or outcome.recording, outcome=outcome, status=outcome.status)


def _log_outcome(outcome: TrialOutcome) -> None:
    if outcome.status == "failed":
        logger.warning("trial %s from %s failed: %s", outcome.trial_id, outcome.recording, outcome.error.splitlines()[0]
                       if outcome.error else "")
    else:
        logger.info("trial %s from %s %s: %d frames in %.1f s", outcome.trial_id, outcome.recording, outcome.status,
                    outcome.frames, outcome.seconds)
    if outcome.timings_s:
        logger.debug("trial %s stage timings (s): %s", outcome.trial_id,
                     ", ".join(f"{k} {v:.2f}" for k, v in outcome.timings_s.items()))


def _failure(report: IngestReport) -> IngestError:
    error = IngestError(report.summary())
    error.report = report  # type: ignore[attr-defined]
    return error


def absolute(path_or_url: str | os.PathLike[str]) -> str:
    """A local path made absolute (``file://`` kept); any other URL unchanged."""
    text = os.fspath(path_or_url)
    if "://" in text:
        return text
    return os.path.abspath(text)


def _exists_at(url: str, kind: str, options: IngestOptions) -> bool:
    return backend_class(kind).exists(url, storage_options=options.storage_options)


def _remove_dataset(url: str, storage_options: dict[str, Any]) -> None:
    fs, path = url_to_fs(url, storage_options)
    if fs.exists(path):
        fs.rm(path, recursive=True)


def _default_info(url: str) -> DatasetInfo:
    return DatasetInfo(name=os.path.splitext(os.path.basename(url.rstrip("/")))[0] or "uwlpd")


def _prepare(url: str, kind: str, calibrations: Sequence[Calibration], options: IngestOptions) -> set[str]:
    """Create the dataset if needed, add the calibrations, remove staging (``resume``); returns
    the ids of the trials it holds."""
    so = options.storage_options
    if not _exists_at(url, kind, options):
        DatasetWriter.create(url, options.info or _default_info(url), format=kind, storage_options=so,
                             color_codec=options.color_codec).close()
    with DatasetWriter.open(url, storage_options=so) as writer:
        _check_same_codec(writer, options.color_codec)
        for calibration in calibrations:
            if not writer.has_calibration(calibration.id):
                writer.add_calibration(calibration.meta, calibration.points_color, calibration.points_thermal)
        if options.resume:
            writer.remove_staging()
        return set(writer.trial_ids())


def _check_same_codec(writer: DatasetWriter, codec: ColorCodec | None) -> None:
    """A dataset's trials share one color codec: naming another for an existing dataset is an error."""
    if codec is not None and codec != writer.color_codec:
        raise ColorCodecError(
            f"{writer.backend.url} stores color as {writer.color_codec}, not {codec}: every trial of a dataset "
            f"shares one color codec. Ingest into a new dataset, or re-encode this one with `uwlpd convert "
            f"{writer.backend.url} NEW --color-codec {codec}`")


def _plan(sources: list[Source], done: set[str], url: str,
          options: IngestOptions) -> tuple[list[Source], IngestReport]:
    """The sources to run; those whose trial is there already are skipped (``resume``) or fail
    (neither ``resume`` nor ``overwrite``; then, without ``keep_going``, nothing runs)."""
    report = IngestReport(url)
    todo = []
    for source in sources:
        tid = source.trial_id()
        if tid is None or tid not in done or options.overwrite:
            todo.append(source)
        elif options.resume:
            report.outcomes.append(TrialOutcome(source.name, tid, "skipped"))
        else:
            report.outcomes.append(TrialOutcome(source.name, tid, "failed", f"TrialExistsError: {_exists(tid, url)}"))
    if report.failed and not options.keep_going:
        todo = []
    return todo, report


def _run(sources: list[Source], url: str, options: IngestOptions, token: str) -> Iterator[TrialOutcome]:
    args = (url, options, token)
    if options.scheduler:
        yield from _run_dask(sources, args, options.scheduler)
    elif options.workers <= 1 or len(sources) <= 1:
        for source in sources:
            yield write_source(source, *args)
    else:
        items = [str(i) for i in range(len(sources))]
        for item, result in run_in_processes(_write_nth, items, (sources, *args), options.workers):
            if isinstance(result, WorkerDied):  # killed (kill -9, out of memory): this trial only
                source = sources[int(item)]
                yield TrialOutcome(source.name, source.trial_id(), "failed", result.describe())
            else:
                yield result


def _write_nth(item: str, sources: list[Source], url: str, options: IngestOptions, token: str) -> TrialOutcome:
    """:func:`write_source` of ``sources[int(item)]`` (worker processes are handed indices)."""
    return write_source(sources[int(item)], url, options, token)


def _run_dask(sources: list[Source], args: tuple[object, ...], address: str) -> Iterator[TrialOutcome]:
    from uwlpd.errors import require

    distributed = require("distributed", "dask")
    client = distributed.Client(address)  # type: ignore[attr-defined]
    try:
        futures = [client.submit(write_source, s, *args, pure=False) for s in sources]
        try:
            for future in distributed.as_completed(futures):  # type: ignore[attr-defined]
                yield future.result()
        finally:
            client.cancel(futures)
    finally:
        client.close()


def _ingest_via_zarr(sources: list[Source], url: str, options: IngestOptions, counter: ProgressTask,
                     calibrations: Sequence[Calibration]) -> IngestReport:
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
                done, info = set(ds.trial_ids), ds.info
        else:
            info = options.info or _default_info(url)
        todo, planned = _plan(sources, done, url, options)
        for outcome in planned.outcomes:
            _report(counter, outcome)
        stage_options = dataclasses.replace(options, format="zarr", resume=False, overwrite=False, info=info,
                                            wait_s=0.0)
        failure: IngestError | None = None
        try:
            report = _ingest(todo, stage_url, stage_options, counter, calibrations)
        except IngestError as exc:
            failure, report = exc, exc.report  # type: ignore[attr-defined]
        report.dataset = url
        report.outcomes = planned.outcomes + report.outcomes
        if (exists or report.written) and os.path.exists(stage_url):  # writing nothing creates no dataset
            writer = DatasetWriter.open(url) if exists else DatasetWriter.create(url, info, format="hdf5")
            with writer, open_dataset(stage_url) as stage:
                copy_trials(stage, writer, overwrite=options.overwrite)
        if failure is not None or report.failed:
            raise failure or _failure(report)
        return report
    finally:
        shutil.rmtree(staging, ignore_errors=True)
