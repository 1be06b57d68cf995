"""Local worker processes that survive the death of one of them.

``concurrent.futures.ProcessPoolExecutor`` breaks as a whole when a worker is killed (kill -9,
the out-of-memory killer): every pending task fails with ``BrokenProcessPool``, and which task
the dead worker held is not known. Here each worker is a spawned process with its own pipe and
runs one item at a time, so the parent always knows which item a worker holds. A worker that dies
costs exactly that item (a :class:`WorkerDied` result) and is replaced while items remain.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import signal
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from typing import Any, TypeVar

R = TypeVar("R")


@dataclass(frozen=True)
class WorkerDied:
    """The worker holding ``item`` ended before it returned a result.

    Attributes:
        item: the item it held.
        exitcode: the process's exit code; negative: the number of the signal that ended it.
    """

    item: str
    exitcode: int | None

    def describe(self) -> str:
        """``worker died: signal 9 (SIGKILL)``, or ``worker died: exit code 3``."""
        code = self.exitcode
        if code is not None and code < 0:
            try:
                name = f" ({signal.Signals(-code).name})"
            except ValueError:
                name = ""
            return f"worker died: signal {-code}{name}"
        return f"worker died: exit code {code}"


@dataclass
class _Worker:
    process: BaseProcess
    conn: Connection
    item: str | None = None


def _serve(conn: Connection, task: Callable[..., Any], args: tuple[Any, ...]) -> None:
    """A worker's loop: run ``task(item, *args)`` for each item received, until ``None``."""
    while True:
        try:
            item = conn.recv()
        except (EOFError, OSError):  # the parent is gone
            return
        if item is None:
            return
        conn.send((item, task(item, *args)))


def run_in_processes(task: Callable[..., R], items: Sequence[str], args: tuple[Any, ...],
                     workers: int) -> Iterator[tuple[str, R | WorkerDied]]:
    """``(item, task(item, *args))`` for every item, in the order they finish, in ``workers``
    spawned processes; a worker that dies gives ``(item, WorkerDied)`` for the item it held.

    ``task`` and ``args`` must pickle; ``task`` should catch its own errors (an exception that
    escapes it ends the worker, reported as :class:`WorkerDied` with exit code 1). Closing the
    iterator early lets the running items finish and starts no new ones.
    """
    context = multiprocessing.get_context("spawn")
    pending = deque(items)
    pool: list[_Worker] = []

    def start() -> None:
        mine, theirs = context.Pipe()
        process = context.Process(target=_serve, args=(theirs, task, args), name="uwlpd-worker")
        process.start()
        theirs.close()
        worker = _Worker(process, mine)
        pool.append(worker)
        hand_out(worker)

    def hand_out(worker: _Worker) -> None:
        worker.item = pending.popleft() if pending else None
        with contextlib.suppress(OSError):  # already dead: its sentinel reports it, with this item
            worker.conn.send(worker.item)
        if worker.item is None:
            retire(worker)

    def retire(worker: _Worker) -> None:
        worker.process.join()
        worker.conn.close()
        pool.remove(worker)

    try:
        for _ in range(min(workers, len(pending))):
            start()
        while pool:
            ready = set(wait([w.conn for w in pool] + [w.process.sentinel for w in pool]))
            for worker in [w for w in pool if w.conn in ready or w.process.sentinel in ready]:
                result = _receive(worker)
                if result is not None:
                    yield result
                    hand_out(worker)
                elif not worker.process.is_alive():
                    held = worker.item
                    retire(worker)
                    if held is not None:
                        yield held, WorkerDied(held, worker.process.exitcode)
                    if pending:
                        start()
    finally:
        pending.clear()
        for worker in list(pool):  # let running items finish, as ProcessPoolExecutor's shutdown does
            with contextlib.suppress(OSError):
                worker.conn.send(None)
            retire(worker)


def _receive(worker: _Worker) -> tuple[str, Any] | None:
    """The worker's result if one is waiting, else ``None`` (nothing yet, or the pipe closed)."""
    try:
        if not worker.conn.poll():
            return None
        item, result = worker.conn.recv()
    except (EOFError, OSError):
        return None
    return str(item), result
