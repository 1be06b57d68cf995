"""Progress reports: one event type and one callback type for everything that takes long.

The library draws nothing and prints nothing about progress. A function that does long work
takes ``progress: Progress | None = None`` and calls it with a :class:`ProgressEvent` when it
starts a task and after each unit of it: trials of an ingest, convert, evaluation or site,
bytes of hashing and uploads, records of digests, views of a calibration, frames of a rerun
export, steps of training. The command line turns the events into tqdm bars on a terminal
(``uwlpd.cli.common.ProgressBars``); a script can collect, log or ignore them.

Every task reports the same way:

- the first event has ``done`` at the task's start (0, or the step a resumed run starts from)
  and no ``item``, so a bar can be drawn before the first unit is finished;
- ``done`` never decreases from one event of a task to the next;
- when a task completes, its last event has ``done == total``; a task whose size is not known
  up front (``total`` ``None``, e.g. the views of a board recording) ends with one event whose
  ``total`` is set to ``done``. A task that fails or is stopped early simply sends no more.

Events of one task come one at a time, in order, even where the work runs in threads (the
reporting is serialized by a lock); they may come from a worker thread, so a callback must be
quick and must not assume the main thread. An exception raised by the callback stops the work
as an error of the function would.

This module imports nothing of uwlpd: every room may use it.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

__all__ = ["Progress", "ProgressEvent", "ProgressTask"]


@dataclass(frozen=True)
class ProgressEvent:
    """Where one task of a long call stands.

    Attributes:
        task: what is counted, the same name for every event of the task: ``"ingest"``,
            ``"convert"``, ``"copy"``, ``"frame index"``, ``"flow"``, ``"evaluate"``, ``"sha256"``,
            ``"verify"``, ``"digests"``, ``"upload"``, ``"calibrate"``, ``"export rerun"``,
            ``"site"``, ``"train"``, ``"demo"``.
        done: units done so far (a count, or bytes).
        total: units the task will do when done, ``None`` while unknown.
        unit: what a unit is: ``"trial"``, ``"B"`` (bytes), ``"record"``, ``"view"``,
            ``"frame"``, ``"step"``, ``"stage"``.
        item: what was just finished (a trial id, a file's relative path, a view's name, a
            demo stage in words), ``None`` on the first event.
        info: more about the unit just finished, by key, as each task documents it (e.g. an
            ingest's ``"outcome"``, a training step's ``"loss"`` and ``"steps_per_s"``).
    """

    task: str
    done: float
    total: float | None
    unit: str
    item: str | None = None
    info: Mapping[str, object] = field(default_factory=lambda: MappingProxyType({}))

    @property
    def finished(self) -> bool:
        """Whether this is the task's last event: ``done`` has reached a known ``total``."""
        return self.total is not None and self.done >= self.total


Progress = Callable[[ProgressEvent], None]
"""A progress callback: called with each :class:`ProgressEvent` of a long call."""


class ProgressTask:
    """The counter of one task, sending its events to a callback (or nowhere when it is ``None``).

    The first event is sent when it is made. Safe to advance from several threads: the count and
    the call to the callback happen under one lock, so the callback sees the events one at a time
    with ``done`` non-decreasing.

    Args:
        progress: the callback, or ``None`` (then nothing is sent and nothing is counted in vain).
        task, total, unit: as in :class:`ProgressEvent`.
        done: where the task starts (a resumed run's step).
    """

    def __init__(self, progress: Progress | None, task: str, total: float | None, unit: str, *,
                 done: float = 0) -> None:
        self.progress, self.task, self.total, self.unit, self.done = progress, task, total, unit, done
        self._lock = threading.Lock()
        self._send(0, None, {})

    def advance(self, amount: float = 1, item: str | None = None, **info: object) -> None:
        """Count ``amount`` more units done, the last of them ``item``, and send the event."""
        self._send(amount, item, info)

    def finish(self) -> None:
        """End a task whose total was unknown: send one event with ``total`` set to ``done``.
        A task with a known total needs no call (its last :meth:`advance` ends it)."""
        if self.total is None and self.progress is not None:
            with self._lock:
                self.total = self.done
                self.progress(ProgressEvent(self.task, self.done, self.total, self.unit))

    def _send(self, amount: float, item: str | None, info: Mapping[str, object]) -> None:
        if self.progress is None:
            return
        with self._lock:
            self.done += amount
            self.progress(ProgressEvent(self.task, self.done, self.total, self.unit, item, MappingProxyType(info)))
