"""Run a :class:`RecordingWriter` on a background thread, so encoding and compression (which
release the GIL) overlap with rendering on the other core."""

from __future__ import annotations

import queue
import threading
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uwlpd.synth.writers.base import RecordingWriter

_STOP = object()


class ThreadedWriter:
    """Forward every write to ``inner`` on a worker thread; :meth:`close` joins and re-raises.

    Args:
        inner: the writer that does the work.
        depth: frames allowed in flight (bounds memory).
    """

    def __init__(self, inner: RecordingWriter, depth: int = 8) -> None:
        self._inner = inner
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=depth)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="uwlpd-synth-writer", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is _STOP:
                return
            if self._error is None:
                name, stamp_ns, img = item
                try:
                    getattr(self._inner, name)(stamp_ns, img)
                except BaseException as exc:  # re-raised in close()
                    self._error = exc

    def _put(self, name: str, stamp_ns: int, img: NDArray[Any]) -> None:
        if self._error is not None:
            raise self._error
        self._queue.put((name, stamp_ns, img))

    def write_color(self, stamp_ns: int, rgb: NDArray[np.uint8]) -> None:
        """Queue one color frame."""
        self._put("write_color", stamp_ns, rgb)

    def write_depth(self, stamp_ns: int, depth_mm: NDArray[np.uint16]) -> None:
        """Queue one depth frame."""
        self._put("write_depth", stamp_ns, depth_mm)

    def write_thermal(self, stamp_ns: int, counts: NDArray[np.uint16]) -> None:
        """Queue one thermal frame."""
        self._put("write_thermal", stamp_ns, counts)

    def close(self) -> None:
        """Drain the queue, close ``inner`` and re-raise the first error of the worker."""
        self._queue.put(_STOP)
        self._thread.join()
        self._inner.close()
        if self._error is not None:
            raise self._error
