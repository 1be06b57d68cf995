"""Which trials a loader uses: ids and/or a query.

Splits belong to releases, which sit beside the loaders, not below them: whoever holds a split
name (the CLI, :mod:`uwlpd.training`) resolves it to trial ids first
(:func:`uwlpd.release.splits.split_trial_ids`) and passes those.
"""

from __future__ import annotations

from collections.abc import Sequence

from uwlpd.errors import LoaderError
from uwlpd.store.dataset import Dataset


def select_trials(dataset: Dataset, trials: Sequence[str] | None = None, query: str | None = None) -> list[str]:
    """Trial ids: ``trials`` (in order), or all; narrowed to a query.

    Args:
        dataset: an open dataset.
        trials: trial ids (default: every trial, in catalog order).
        query: keep only trials matching this query (DESIGN.md query language).

    Raises:
        LoaderError: a trial id is not in the dataset.
        QueryError: the query does not parse or names an unknown field.
    """
    chosen = list(trials) if trials is not None else list(dataset.trial_ids)
    missing = [t for t in chosen if t not in dataset.trials]
    if missing:
        raise LoaderError(f"trial(s) not in {dataset.url}: {', '.join(missing)}")
    if query is not None:
        matching = set(dataset.query(query))
        chosen = [t for t in chosen if t in matching]
    return chosen
