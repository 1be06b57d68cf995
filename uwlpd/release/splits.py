"""Splits: named queries over the trial catalog, stored in a release's manifest.

A split is a query (``docs/query.md``), for example ``train: collection != "test"`` or, for
simulated data, ``test: target == "dog_dish"``. It is kept as text, so a loader resolves it
against the release's own catalog: ``split_trial_ids(release, "test")``.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Mapping
from typing import Any

from uwlpd.errors import QueryError, SplitError
from uwlpd.release.hashing import FileTree, storage_errors
from uwlpd.release.manifest import MANIFEST_NAME, Split
from uwlpd.release.reading import enclosing_release, read_manifest, store_url
from uwlpd.store import tables
from uwlpd.store.catalog import Catalog
from uwlpd.store.dataset import Dataset, open_dataset

SPLIT_NAME_PATTERN = r"^[A-Za-z][A-Za-z0-9_.-]{0,63}$"
_NAME_RE = re.compile(SPLIT_NAME_PATTERN)


def parse_split(text: str) -> tuple[str, str]:
    """Parse ``name=EXPR`` (as given to ``release build --split``) into ``(name, expr)``.

    >>> parse_split('test=target == "dog_dish"')
    ('test', 'target == "dog_dish"')
    """
    name, sep, expression = text.partition("=")
    name, expression = name.strip(), expression.strip()
    if not sep or not expression:
        raise SplitError(f"split {text!r} is not NAME=EXPRESSION, e.g. test='collection == \"test\"'")
    return check_split_name(name), expression


def check_split_name(name: str) -> str:
    """Return ``name`` if it is a valid split name, else raise :class:`SplitError`."""
    if not _NAME_RE.fullmatch(name):
        raise SplitError(
            f"split name {name!r} is invalid: 1-64 letters, digits, '_', '.', '-', starting with a letter"
        )
    return name


def resolve_splits(splits: Mapping[str, str], catalog: Catalog) -> dict[str, Split]:
    """Check every split's query against ``catalog`` and count the trials it selects.

    Raises:
        SplitError: a bad name or a query that does not parse or names an unknown field.
    """
    out: dict[str, Split] = {}
    for name, expression in sorted(splits.items()):
        check_split_name(name)
        try:
            ids = catalog.query(expression)
        except QueryError as exc:
            raise SplitError(f"split {name!r}: {exc}") from None
        out[name] = Split(query=expression, trials=len(ids))
    return out


SPLIT_TABLE_COLUMNS = ("split", "trial_id")
"""Columns of ``splits.parquet``: the split's name and the id of one of its trials."""


def split_members(splits: Mapping[str, Split], catalog: Catalog) -> dict[str, list[str]]:
    """``{"split": [...], "trial_id": [...]}``: one row per trial of each split (splits by name,
    trials in catalog order), the columns of ``splits.parquet``."""
    names: list[str] = []
    ids: list[str] = []
    for name in sorted(splits):
        selected = catalog.query(splits[name].query)
        names += [name] * len(selected)
        ids += selected
    return {"split": names, "trial_id": ids}


def write_split_table(path: str | os.PathLike[str], splits: Mapping[str, Split], catalog: Catalog) -> int:
    """Write ``splits.parquet`` (:func:`split_members`, two string columns); returns its rows.

    Raises:
        MissingDependencyError: pyarrow is not installed (``pip install 'uwlpd[tables]'``).
    """
    members = split_members(splits, catalog)
    tables.write_parquet(members, dict.fromkeys(SPLIT_TABLE_COLUMNS, "str"), path)
    return len(members["trial_id"])


def splits_from_args(items: Iterable[str]) -> dict[str, str]:
    """``name -> expr`` from repeated ``name=EXPR`` options; a name given twice is an error."""
    out: dict[str, str] = {}
    for item in items:
        name, expression = parse_split(item)
        if name in out:
            raise SplitError(f"split {name!r} is given twice")
        out[name] = expression
    return out


@storage_errors
def release_splits(
    release_dir: str | os.PathLike[str], storage_options: dict[str, Any] | None = None,
) -> dict[str, str]:
    """The splits of a release: name -> query expression."""
    manifest = read_manifest(release_dir, storage_options)
    return {name: split.query for name, split in manifest.splits.items()}


@storage_errors
def split_trial_ids(dataset_or_release: Dataset | str | os.PathLike[str], name: str) -> list[str]:
    """Ids of the trials in split ``name``, in catalog order.

    Args:
        dataset_or_release: a release (directory or URL), the dataset store inside one, or a
            :class:`Dataset` opened from such a store.
        name: the split, e.g. ``"test"``.

    Raises:
        SplitError: the dataset is not part of a release, or the release has no such split.
    """
    if isinstance(dataset_or_release, Dataset):
        release = _release_of(dataset_or_release.url)
        return _select(read_manifest(release).splits, name, release, dataset_or_release)
    location = os.fspath(dataset_or_release)
    release = location if _is_release(location) else _release_of(location)
    manifest = read_manifest(release)
    with open_dataset(store_url(release, manifest)) as ds:
        return _select(manifest.splits, name, release, ds)


def _is_release(location: str) -> bool:
    return FileTree.at(location).exists(MANIFEST_NAME)


def _release_of(dataset_url: str) -> str:
    release = enclosing_release(dataset_url)
    if release is None:
        raise SplitError(
            f"{dataset_url} is not inside a release (no manifest.json beside it); splits are "
            "defined by releases: uwlpd release build ... --split NAME=EXPR"
        )
    return release


def _select(splits: Mapping[str, Split], name: str, release: str, ds: Dataset) -> list[str]:
    if name not in splits:
        known = ", ".join(sorted(splits)) or "none"
        raise SplitError(f"release {release} has no split {name!r}; its splits: {known}")
    try:
        return ds.query(splits[name].query)
    except QueryError as exc:
        raise SplitError(f"split {name!r} of {release}: {exc}") from None
