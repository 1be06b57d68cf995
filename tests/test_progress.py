"""The progress events (uwlpd.progress): one task's counter, from one thread or many."""

from __future__ import annotations

import itertools
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest

import uwlpd
from tests.progress_checks import completed_task
from uwlpd.progress import ProgressEvent, ProgressTask


def test_a_task_reports_its_start_each_unit_and_its_end() -> None:
    events: list[ProgressEvent] = []
    counter = ProgressTask(events.append, "copy", 3, "trial")
    for tid in ("a", "b", "c"):
        counter.advance(item=tid, size=len(tid))
    assert [(e.done, e.item) for e in events] == [(0, None), (1, "a"), (2, "b"), (3, "c")]
    assert [e.finished for e in events] == [False, False, False, True]
    assert events[1].info == {"size": 1} and events[0].info == {}
    completed_task(events, "copy", 3, "trial")
    assert uwlpd.ProgressEvent is ProgressEvent  # the public API names it


def test_an_unknown_total_is_set_by_finish() -> None:
    events: list[ProgressEvent] = []
    counter = ProgressTask(events.append, "calibrate", None, "view")
    counter.advance(item="v0")
    counter.advance(item="v1")
    assert not any(e.finished for e in events) and events[-1].total is None
    counter.finish()
    assert events[-1] == ProgressEvent("calibrate", 2, 2, "view")
    completed_task(events, "calibrate", 2, "view")
    ProgressTask(events.append, "bytes", 10, "B").finish()  # a known total: finish sends nothing more
    assert [e.done for e in events if e.task == "bytes"] == [0]


def test_no_callback_costs_nothing_and_fails_nothing() -> None:
    counter = ProgressTask(None, "ingest", 2, "trial", done=1)
    counter.advance(item="x")
    counter.finish()
    assert counter.done == 1  # nothing counted where nobody listens


def test_events_are_frozen() -> None:
    event = ProgressEvent("train", 1, 2, "step", None, {"loss": 0.5})
    with pytest.raises(AttributeError):
        event.done = 2  # type: ignore[misc]


def test_worker_threads_report_one_at_a_time_in_order() -> None:
    """64 units from 8 threads: the callback never runs twice at once, ``done`` rises by each amount."""
    events: list[ProgressEvent] = []
    inside = threading.Semaphore(1)
    overlaps: list[int] = []

    def callback(event: ProgressEvent) -> None:
        if not inside.acquire(blocking=False):
            overlaps.append(1)
            return
        try:
            time.sleep(0.0005)  # widen the window in which a second caller would overlap
            events.append(event)
        finally:
            inside.release()

    sizes = [i % 5 + 1 for i in range(64)]
    counter = ProgressTask(callback, "sha256", sum(sizes), "B")
    with ThreadPoolExecutor(max_workers=8) as pool:
        list(pool.map(lambda i: counter.advance(sizes[i], item=f"f{i}"), range(64)))
    assert overlaps == []
    assert len(events) == 65 and sorted(e.item for e in events[1:]) == sorted(f"f{i}" for i in range(64))
    for before, after in itertools.pairwise(events):
        assert after.done - before.done == sizes[int(after.item[1:])]  # type: ignore[index]
    completed_task(events, "sha256", sum(sizes), "B")
