"""Checks of the progress events a library call sent (uwlpd.progress), shared by the rooms' tests."""

from __future__ import annotations

from uwlpd.progress import ProgressEvent


def completed_task(events: list[ProgressEvent], task: str, total: float, unit: str,
                   start: float = 0) -> list[ProgressEvent]:
    """The events of ``task``, checked to be one whole task: a first event at ``start`` naming no
    item, ``done`` never decreasing, one unit throughout, and a last (and only finished) event whose
    ``done`` and ``total`` are both ``total``. Returns them for more checks."""
    mine = [e for e in events if e.task == task]
    assert mine, f"no {task!r} events; tasks seen: {sorted({e.task for e in events})}"
    assert mine[0].done == start and mine[0].item is None, mine[0]
    dones = [e.done for e in mine]
    assert dones == sorted(dones), dones
    assert {e.unit for e in mine} == {unit}
    assert mine[-1].done == total and mine[-1].total == total, mine[-1]
    assert [e.finished for e in mine].count(True) == 1 and mine[-1].finished
    return mine
