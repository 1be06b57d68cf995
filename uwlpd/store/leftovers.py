"""What interrupted writes leave behind, found and removed by the next writer under the lock.

A local dataset's leftovers are, all hidden:

- ``trials/.partial-*``, ``trials/.trash-*`` and the same under ``calibrations/`` (Zarr groups
  of a write that never committed, or old trials an overwrite was replacing);
- ``*.<hex>.partial`` files that zarr-python writes and renames into place, in the root,
  ``trials/``, ``calibrations/`` and ``catalog/``;
- beside the dataset: ``.<name>.partial-*`` (a new dataset being converted, an HDF5 writing
  session) and ``.<name>.stage-*`` (the Zarr staging of an HDF5 ingest), and the lock files
  of those (``..<name>.partial-*.uwlpd-lock``).

A ``.trash-<id>-<hex>`` whose ``<id>`` is absent is the old trial of a replace killed between
its two renames: it is renamed back, not removed.

Only the writer that holds the dataset's lock (:mod:`uwlpd.store.lock`) may remove them:
while a writer runs, these are its work in progress.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil

from uwlpd.store import layout
from uwlpd.store.backend import is_remote, local_path

_ZARR_TEMP = re.compile(r"\.[0-9a-f]{32}" + re.escape(layout.ZARR_TEMP_SUFFIX) + "$")
_GROUP_DIRS = (layout.TRIALS, layout.CALIBRATIONS)
_FILE_DIRS = ("", layout.TRIALS, layout.CALIBRATIONS, layout.CATALOG)


def find_leftovers(url: str) -> list[str]:
    """Paths of the leftovers of interrupted writes of the local dataset at ``url``, sorted
    (none for a remote URL: object stores are not scanned)."""
    if is_remote(url):
        return []
    path = os.path.abspath(local_path(url).rstrip("/"))
    found = _siblings(path)
    if os.path.isdir(path):
        for group in _GROUP_DIRS:
            found += [p for p in _entries(os.path.join(path, group))
                      if os.path.basename(p).startswith((layout.PARTIAL_PREFIX, layout.TRASH_PREFIX))]
        for directory in _FILE_DIRS:
            found += [p for p in _entries(os.path.join(path, directory))
                      if os.path.isfile(p) and _ZARR_TEMP.search(os.path.basename(p))]
        for group in _GROUP_DIRS:  # inside committed groups, any file zarr never renamed into place
            for entry in _entries(os.path.join(path, group)):
                found += _partial_files(entry)
    return sorted(set(found))


def remove_leftovers(url: str) -> list[str]:
    """Remove :func:`find_leftovers` (call only while holding the dataset's lock).

    Returns:
        The paths removed.
    """
    restored = _restore_trash(url)
    removed = [p for p in find_leftovers(url) if p not in restored]
    for path in removed:
        if os.path.isdir(path) and not os.path.islink(path):
            shutil.rmtree(path, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                os.remove(path)
    return removed


def _restore_trash(url: str) -> list[str]:
    """Rename back a ``.trash-<name>-<hex>`` whose ``<name>`` is gone: a replace (an overwrite,
    an ``add_derived``) killed between its two renames, which leaves the old group complete."""
    if is_remote(url):
        return []
    root = os.path.abspath(local_path(url).rstrip("/"))
    restored = []
    for group in _GROUP_DIRS:
        for path in sorted(_entries(os.path.join(root, group))):
            base = os.path.basename(path)
            if not base.startswith(layout.TRASH_PREFIX) or "-" not in base[len(layout.TRASH_PREFIX):]:
                continue
            final = os.path.join(os.path.dirname(path), base[len(layout.TRASH_PREFIX):].rsplit("-", 1)[0])
            if not os.path.exists(final) and os.path.isfile(os.path.join(path, "zarr.json")):
                os.rename(path, final)
                restored.append(path)
    return restored


def _partial_files(group: str) -> list[str]:
    if not os.path.isdir(group) or os.path.basename(group).startswith("."):
        return []
    return [os.path.join(root, name) for root, _, names in os.walk(group) for name in names
            if name.endswith(layout.ZARR_TEMP_SUFFIX)]


def _siblings(path: str) -> list[str]:
    directory, base = os.path.split(path)
    prefixes = tuple(f"{dot}.{base}{infix}" for infix in (layout.PARTIAL_PREFIX, layout.STAGE_INFIX)
                     for dot in ("", "."))  # "..<name>.partial-*": the lock file of a staged new dataset
    return [os.path.join(directory, n) for n in _names(directory) if n.startswith(prefixes)]


def _entries(directory: str) -> list[str]:
    return [os.path.join(directory, n) for n in _names(directory)]


def _names(directory: str) -> list[str]:
    try:
        return os.listdir(directory or ".")
    except (FileNotFoundError, NotADirectoryError):
        return []
