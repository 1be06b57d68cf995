"""``release build``: an immutable, checksummed, documented release of a dataset.

The release is built in a hidden directory beside the output (``.<name>.partial-<hex>``),
verified against its own manifest, and renamed into place; a failed build leaves nothing. A
build holds the output's lock (``uwlpd.release.staging``) and first removes the staging of an
earlier build that was killed, so a rerun completes and leaves no leftover.
Layout of a release (``docs/releases.md``)::

    RELEASE/
      dataset.zarr/ | dataset.h5   the dataset store, content version set to the release's
      trials.csv                   the catalog, one row per trial
      trials.parquet               the same table, typed (Catalog.to_arrow)
      frames.parquet               the frame table, one row per frame (trial_id, frame, frame fields)
      splits.parquet               the trials of each split, one row per (split, trial_id)
      README.md                    dataset card
      croissant.json               Croissant 1.0 JSON-LD with RAI fields
      site/                        with ``site=``: the dataset browser (``uwlpd browse``), linked from the card
      manifest.json                sha256 + size of every other file, digests, versions, splits
"""

from __future__ import annotations

import datetime as dt
import os
import shutil
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from uwlpd import __version__
from uwlpd.errors import LayoutError, ReleaseError, ReleaseExistsError
from uwlpd.meta.version import FORMAT_VERSION
from uwlpd.progress import Progress
from uwlpd.release.card import render_card
from uwlpd.release.croissant import croissant_bytes, render_croissant
from uwlpd.release.diff import check_version_bump, diff_stores
from uwlpd.release.digest import dataset_digests
from uwlpd.release.hashing import FileTree, default_workers, hash_files, storage_errors
from uwlpd.release.manifest import (
    CARD_NAME,
    CROISSANT_NAME,
    FRAMES_TABLE_NAME,
    MANIFEST_NAME,
    SITE_NAME,
    SPLITS_TABLE_NAME,
    STORE_NAMES,
    TRIALS_PARQUET_NAME,
    TRIALS_TABLE_NAME,
    ParentRelease,
    ReleaseManifest,
    manifest_bytes,
    manifest_digest,
    parse_manifest,
    semver_key,
)
from uwlpd.release.reading import read_manifest_bytes, release_tree, store_url
from uwlpd.release.splits import resolve_splits, write_split_table
from uwlpd.release.staging import output_lock, staging_directory, write_atomic
from uwlpd.release.summary import ReleaseSummary, summarize, trials_csv
from uwlpd.release.verify import verify_release
from uwlpd.store import layout
from uwlpd.store.backend import is_remote, local_path
from uwlpd.store.dataset import open_dataset
from uwlpd.store.validate import validate_dataset
from uwlpd.store.writer import DatasetWriter

SiteBuilder = Callable[[Path, Path], None]
"""Writes a dataset browser: called with the release's store and the new folder to build it in.
The release room draws no pictures, so the caller (``uwlpd release build --site``) passes
:func:`uwlpd.viz.site.build_site` in."""


@storage_errors
def build_release(
    dataset: str | os.PathLike[str], output: str | os.PathLike[str], version: str, *,
    parent: str | os.PathLike[str] | None = None, splits: Mapping[str, str] | None = None,
    workers: int | None = None, progress: Progress | None = None, site: SiteBuilder | None = None,
    storage_options: Mapping[str, Any] | None = None,
) -> ReleaseManifest:
    """Build release ``version`` of ``dataset`` in the new directory ``output``.

    Args:
        dataset: a local dataset (Zarr directory or HDF5 file).
        output: the release directory to create; it must not exist.
        version: the release's content version (semver), written into the copy's DatasetInfo.
        parent: the previous release (directory or URL); the semver rules are checked against it.
        splits: name -> query; default: the parent's splits.
        workers: threads for digests and hashing (default: one per core).
        progress: gets the build's tasks in turn: ``"digests"`` (records), ``"sha256"`` (bytes of
            every file the manifest lists: ``total`` is their sum) and the ``"verify"`` of the
            finished release (the same bytes again). A site builder reports its own progress.
        site: builds the dataset browser into ``site/`` from the release's store (after its
            version is set), before the card, which links to it; its files are in the manifest.
        storage_options: of the fsspec file system of a remote ``parent`` (credentials,
            ``endpoint_url``); never logged nor written into the release.

    Returns:
        The manifest written.

    Raises:
        ReleaseExistsError: ``output`` exists. VersionBumpError: the version breaks the semver
        rules. SplitError: a bad split. LayoutError: the dataset is not valid.
    """
    semver_key(version)
    out = Path(output).absolute()
    _refuse_existing(out)
    so = dict(storage_options or {})
    job = _Job(source=_local_store(dataset), version=version, parent=_parent(parent, so), splits={},
               workers=workers or default_workers(), progress=progress, site=site, storage_options=so)
    job.splits = dict(splits) if splits is not None else {
        n: s.query for n, s in (job.parent.manifest.splits.items() if job.parent else ())
    }
    with output_lock(out, "built"):
        _refuse_existing(out)
        with staging_directory(out) as tmp:
            manifest = _build_in(tmp, job)
            os.rename(tmp, out)
    return manifest


def _refuse_existing(out: Path) -> None:
    if os.path.lexists(out):
        raise ReleaseExistsError(f"{out} already exists; a release is immutable, choose a new directory")


@dataclass
class _Parent:
    location: str
    manifest: ReleaseManifest
    ref: ParentRelease


@dataclass
class _Job:
    source: Path
    version: str
    parent: _Parent | None
    splits: dict[str, str]
    workers: int
    progress: Progress | None
    site: SiteBuilder | None = None
    storage_options: dict[str, Any] = field(default_factory=dict, repr=False)


def _local_store(dataset: str | os.PathLike[str]) -> Path:
    text = os.fspath(dataset)
    if is_remote(text):
        raise ReleaseError(f"{text}: build a release from a local dataset; copy it locally first")
    path = Path(local_path(text)).absolute()
    if path.is_dir():
        FileTree.at(path).sizes()  # refuses symbolic links and special files in the dataset
    report = validate_dataset(str(path))
    if not report.ok:
        raise LayoutError(f"{path} is not a valid dataset; fix it first:\n  " + "\n  ".join(report.problems))
    return path


def _parent(parent: str | os.PathLike[str] | None, storage_options: dict[str, Any]) -> _Parent | None:
    if parent is None:
        return None
    tree = release_tree(parent, storage_options)
    data = read_manifest_bytes(tree)
    manifest = parse_manifest(data, tree.url(MANIFEST_NAME))
    ref = ParentRelease(version=manifest.version, manifest_sha256=manifest_digest(data))
    return _Parent(os.fspath(parent), manifest, ref)


def _build_in(tmp: Path, job: _Job) -> ReleaseManifest:
    store_format: Literal["zarr", "hdf5"] = "hdf5" if job.source.is_file() else "zarr"
    store = STORE_NAMES[store_format]
    _copy_store(job.source, tmp / store)
    _set_version(tmp / store, job.version)
    _drop_leftovers(tmp / store)
    with open_dataset(tmp / store) as ds:
        trials, calibrations = dataset_digests(ds.backend, ds.trial_ids, ds.calibration_ids,
                                               workers=job.workers, progress=job.progress)
        manifest = ReleaseManifest(
            name=ds.info.name, version=job.version, format_version=FORMAT_VERSION, uwlpd_version=__version__,
            created=_now(), store=store, store_format=store_format,
            parent=job.parent.ref if job.parent else None, splits=resolve_splits(job.splits, ds.catalog),
            trials=trials, calibrations=calibrations,
        )
        changes: list[str] = []
        if job.parent is not None:
            with open_dataset(store_url(job.parent.location, job.parent.manifest),
                              storage_options=job.storage_options) as previous:
                diff = diff_stores(job.parent.manifest, manifest, previous.backend, ds.backend)
            check_version_bump(job.parent.manifest, job.version, manifest, diff)
            changes = diff.lines()
        summary = summarize(ds, manifest.splits, store, changes)
        ds.frames.all().to_parquet(tmp / FRAMES_TABLE_NAME)
        ds.catalog.to_parquet(tmp / TRIALS_PARQUET_NAME)
        summary.split_rows = write_split_table(tmp / SPLITS_TABLE_NAME, manifest.splits, ds.catalog)
    if job.site is not None:
        job.site(tmp / store, tmp / SITE_NAME)
        summary.site = f"{SITE_NAME}/index.html"
    _write_documents(tmp, summary)
    tree = FileTree.at(tmp)
    sizes = tree.sizes()
    files = hash_files(tree, sizes, sizes=sizes, workers=job.workers, progress=job.progress, task="sha256")
    manifest = manifest.model_copy(update={"files": files})
    write_atomic(tmp / MANIFEST_NAME, manifest_bytes(manifest))
    verify_release(tmp, workers=job.workers, progress=job.progress, digests=False).raise_for_problems()
    return manifest


def _write_documents(tmp: Path, summary: ReleaseSummary) -> None:
    """``trials.csv``, the card, and the Croissant file that describes them and the Parquet tables."""
    (tmp / TRIALS_TABLE_NAME).write_bytes(trials_csv(summary.rows))
    (tmp / CARD_NAME).write_text(render_card(summary))
    names = [TRIALS_TABLE_NAME, TRIALS_PARQUET_NAME, FRAMES_TABLE_NAME, SPLITS_TABLE_NAME, CARD_NAME]
    described = hash_files(FileTree.at(tmp), names)
    (tmp / CROISSANT_NAME).write_bytes(croissant_bytes(render_croissant(summary, described)))


def _copy_store(source: Path, target: Path) -> None:
    if source.is_file():
        shutil.copy2(source, target)
        return

    def leftovers(_directory: str, names: list[str]) -> list[str]:
        return [n for n in names if is_leftover(n)]

    shutil.copytree(source, target, ignore=leftovers)


def is_leftover(name: str) -> bool:
    """Whether a file or directory name in a store is staging or trash, never data: hidden names
    (``.partial-*``, ``.trash-*``, locks) and Zarr's interrupted writes (``zarr.<hex>.partial``)."""
    return layout.is_hidden(name) or name.endswith(".partial")


def _drop_leftovers(store: Path) -> None:
    """Remove staging that writing the copy's version left in it, so the manifest never lists any."""
    if not store.is_dir():
        return
    for directory, dirs, files in os.walk(store):
        for name in [d for d in dirs if is_leftover(d)]:
            dirs.remove(name)
            shutil.rmtree(os.path.join(directory, name))
        for name in files:
            if is_leftover(name):
                os.unlink(os.path.join(directory, name))


def _set_version(store: Path, version: str) -> None:
    with open_dataset(store) as ds:
        current = ds.catalog_is_current()
    with DatasetWriter.open(store) as writer:
        writer.set_info(writer.info.model_copy(update={"version": version}))
        if not current:
            writer.rebuild_catalog()


def _now() -> str:
    return dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
