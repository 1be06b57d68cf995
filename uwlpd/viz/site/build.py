"""``uwlpd browse``: build the static dataset browser, in parallel, incrementally and atomically.

The site is built in a hidden staging folder beside the output (``.<name>.partial-<hex>``) under
the output's lock, then renamed into place (an earlier site is renamed aside first and removed
after), so a killed build leaves the earlier site or nothing, never half a site. A trial whose
key is unchanged since the earlier build keeps its assets (hard links into the new site, copies
where links fail); the key covers the trial's stored attributes and commit record (its files'
sizes and checksums on local Zarr, the time it was written everywhere), its calibration, the
build parameters and :data:`~uwlpd.viz.site.params.SITE_FORMAT`. Pages are written anew on every
build: they are small, and prev/next links change as trials come and go.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import shutil
from collections.abc import Iterable
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uwlpd.errors import SiteError, SiteExistsError
from uwlpd.progress import Progress, ProgressTask
from uwlpd.release.staging import output_lock, staging_directory, staging_path
from uwlpd.store import layout
from uwlpd.store.commit import canonical_json
from uwlpd.store.dataset import Dataset, open_dataset
from uwlpd.viz.site.pages import write_pages
from uwlpd.viz.site.params import SITE_FORMAT, SiteParams
from uwlpd.viz.site.trial_assets import PAGE_DATA, build_trial_assets, folder_bytes

RECORD_NAME = "build-record.json"
"""The site's build record: which trials it holds, with their keys; marks a folder as a site."""
TRIALS_DIR = "trials"


@dataclass
class SiteReport:
    """What a build did.

    Attributes:
        output: the site folder. trials: trial ids on the site. built, reused: trials whose
        assets were made by this build or kept from the earlier one. calibrations: calibration
        pages. asset_bytes: bytes of each trial's asset folder. total_bytes: the whole site.
    """

    output: Path
    trials: list[str] = field(default_factory=list)
    built: list[str] = field(default_factory=list)
    reused: list[str] = field(default_factory=list)
    calibrations: list[str] = field(default_factory=list)
    asset_bytes: dict[str, int] = field(default_factory=dict)
    total_bytes: int = 0


def build_site(dataset: str | os.PathLike[str], output: str | os.PathLike[str], *, query: str | None = None,
               workers: int = 1, params: SiteParams | None = None, progress: Progress | None = None) -> SiteReport:
    """Build (or update) the browser of ``dataset`` in the folder ``output``.

    Args:
        dataset: the dataset (path or URL). output: the site folder; an existing one must be a
            site this function built (it is updated), anything else is refused.
        query: only the trials this query selects (``docs/query.md``); default all.
        workers: processes that build trial assets. params: sizes and quality.
        progress: gets a ``"site"`` task in trials (``total``: the trials selected), each event
            naming the trial whose assets were just built or kept, ``info["reused"]`` saying which.

    Raises:
        SiteExistsError: ``output`` exists and is not a site. SiteError: the query selects no
        trial, or ``workers`` < 1. QueryError: a bad query. DatasetNotFoundError and the other
        errors of opening a dataset.
    """
    if workers < 1:
        raise SiteError(f"workers must be at least 1, not {workers}")
    chosen = params or SiteParams()
    out = Path(output).absolute()
    _check_output(out)
    with output_lock(out, "built"):
        _check_output(out)
        with staging_directory(out) as tmp:
            report = _build_in(tmp, os.fspath(dataset), out, query, workers, chosen, progress)
            _swap_in(tmp, out)
    report.output = out
    return report


def _check_output(out: Path) -> None:
    if out.is_symlink() or (out.exists() and not (out / RECORD_NAME).is_file()):
        raise SiteExistsError(f"{out} exists and is not a dataset browser (no {RECORD_NAME}); "
                              "choose a new folder or remove it")


def _build_in(tmp: Path, dataset: str, out: Path, query: str | None, workers: int, params: SiteParams,
              progress: Progress | None) -> SiteReport:
    report = SiteReport(out)
    with open_dataset(dataset) as ds:
        ids = _select(ds, query)
        keys = {tid: trial_key(ds, tid, params) for tid in ids}
        url = ds.url
    old = read_record(out)
    (tmp / TRIALS_DIR).mkdir()
    counter = ProgressTask(progress, "site", len(ids), "trial")
    todo = []
    for tid in ids:
        if old.get(tid) == keys[tid] and _reuse(out / TRIALS_DIR / tid, tmp / TRIALS_DIR / tid):
            report.reused.append(tid)
            counter.advance(item=tid, reused=True)
        else:
            todo.append(tid)
    for tid in _run(url, todo, tmp / TRIALS_DIR, workers, params):
        report.built.append(tid)
        counter.advance(item=tid, reused=False)
    pages = {tid: json.loads((tmp / TRIALS_DIR / tid / PAGE_DATA).read_bytes()) for tid in ids}
    with open_dataset(dataset) as ds:
        report.calibrations = write_pages(tmp, ds, pages, params, query)
    report.trials = ids
    report.asset_bytes = {tid: folder_bytes(tmp / TRIALS_DIR / tid) for tid in ids}
    record = {"uwlpd_site": SITE_FORMAT, "trials": keys}
    (tmp / RECORD_NAME).write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
    report.total_bytes = sum(p.stat().st_size for p in tmp.rglob("*") if p.is_file())
    return report


def _select(ds: Dataset, query: str | None) -> list[str]:
    if query is None:
        return list(ds.trial_ids)
    ids = ds.query(query)
    if not ids:
        raise SiteError(f"query {query!r} selects no trial of {ds.url}")
    return sorted(ids)


def trial_key(ds: Dataset, trial_id: str, params: SiteParams) -> str:
    """The build key of a trial's assets: sha256 over what they are drawn from (module docs)."""
    attrs = ds.backend.raw_group_attrs(layout.trial_path(trial_id)) or {}
    cid = ds.trial_meta(trial_id).calibration_id
    calibration = (ds.calibrations[cid].meta.model_dump(mode="json")
                   if cid is not None and cid in ds.calibration_ids else None)
    content = {"site_format": SITE_FORMAT, "params": params.model_dump(mode="json"), "attrs": attrs,
               "calibration": calibration}
    return hashlib.sha256(canonical_json(content)).hexdigest()


def read_record(site: Path) -> dict[str, str]:
    """Trial id -> key of the site's build record (empty: no site, or a record this build cannot use)."""
    try:
        record = json.loads((site / RECORD_NAME).read_bytes())
    except (OSError, ValueError):
        return {}
    if not isinstance(record, dict) or record.get("uwlpd_site") != SITE_FORMAT:
        return {}
    trials = record.get("trials")
    return {str(k): str(v) for k, v in trials.items()} if isinstance(trials, dict) else {}


def _reuse(source: Path, target: Path) -> bool:
    """Link (or copy) an earlier build's asset folder into the new site; ``False`` if it is unusable."""
    if not (source / PAGE_DATA).is_file():
        return False
    target.mkdir()
    for entry in os.scandir(source):
        if entry.is_file(follow_symlinks=False):
            try:
                os.link(entry.path, target / entry.name)
            except OSError:
                shutil.copy2(entry.path, target / entry.name)
    return True


def _run(url: str, ids: list[str], folder: Path, workers: int, params: SiteParams) -> Iterable[str]:
    """Build the assets of ``ids``; yields each id as it is done."""
    if not ids:
        return
    if workers == 1 or len(ids) == 1:
        with open_dataset(url) as ds:
            for tid in ids:
                build_trial_assets(ds, tid, folder / tid, params)
                yield tid
        return
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(min(workers, len(ids)), mp_context=context, initializer=_open_in_worker,
                             initargs=(url,)) as pool:
        futures: dict[Future[None], str] = {
            pool.submit(_worker_build, tid, os.fspath(folder / tid), params.model_dump(mode="json")): tid
            for tid in ids
        }
        try:
            for done in as_completed(futures):
                try:
                    done.result()
                except BrokenProcessPool as exc:
                    raise SiteError(f"a worker process died while drawing trial {futures[done]!r} of {url} "
                                    "(out of memory?); run again, with fewer --workers") from exc
                yield futures[done]
        except BaseException:
            for future in futures:
                future.cancel()
            raise


_WORKER_DATASET: list[Dataset] = []


def _open_in_worker(url: str) -> None:
    _WORKER_DATASET.append(open_dataset(url))


def _worker_build(trial_id: str, folder: str, params: dict[str, Any]) -> None:
    build_trial_assets(_WORKER_DATASET[0], trial_id, Path(folder), SiteParams.model_validate(params))


def _swap_in(tmp: Path, out: Path) -> None:
    """Put the staged site at ``out``: an earlier site is renamed aside first, then removed."""
    if not out.exists():
        os.rename(tmp, out)
        return
    aside = staging_path(out)
    os.rename(out, aside)
    os.rename(tmp, out)
    shutil.rmtree(aside, ignore_errors=True)
