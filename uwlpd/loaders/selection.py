"""Which trials a loader, a training run or an evaluation uses: ids, a query and/or a split."""

from __future__ import annotations

from collections.abc import Sequence

from uwlpd.errors import LoaderError
from uwlpd.store.dataset import Dataset


def select_trials(
    dataset: Dataset, trials: Sequence[str] | None = None, query: str | None = None, split: str | None = None,
) -> list[str]:
    """Trial ids: ``trials`` (in order), or all; narrowed to a release split and to a query.

    Args:
        dataset: an open dataset.
        trials: trial ids (default: every trial, in catalog order).
        query: keep only trials matching this query (DESIGN.md query language).
        split: keep only trials of this split of the release the dataset belongs to
            (:func:`uwlpd.release.splits.split_trial_ids`).

    Raises:
        LoaderError: a trial id is not in the dataset.
        SplitError: the dataset is not in a release, or the release has no such split.
        QueryError: the query does not parse or names an unknown field.
    """
    chosen = list(trials) if trials is not None else list(dataset.trial_ids)
    missing = [t for t in chosen if t not in dataset.trials]
    if missing:
        raise LoaderError(f"trial(s) not in {dataset.url}: {', '.join(missing)}")
    if split is not None:
        from uwlpd.release.splits import split_trial_ids

        in_split = set(split_trial_ids(dataset, split))
        chosen = [t for t in chosen if t in in_split]
    if query is not None:
        matching = set(dataset.query(query))
        chosen = [t for t in chosen if t in matching]
    return chosen
