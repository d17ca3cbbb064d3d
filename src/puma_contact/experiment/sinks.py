"""The block sinks (recorders, viewers) run in a thread beside the loop.

Encoding, compressing and writing a block of ticks costs about as much as simulating it.
The compiled loop releases the GIL, so a second thread writes block k while the loop
simulates block k + 1. The blocks reach every sink in order; a block handed over must not
change afterwards (the loop hands over a copy of its buffer). A sink's exception is kept
and raised in the loop's thread at the next block or at the end, so a full disk still ends
the run as a fault, one block later than the write that failed.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable

import numpy as np

BlockSink = Callable[[np.ndarray], None]
DEPTH = 2  # blocks waiting for the sinks before the loop waits for them


class BackgroundSinks:
    """Feeds blocks to `sinks` from a worker thread; `close()` waits for the last one."""

    def __init__(self, sinks: tuple[BlockSink, ...]) -> None:
        self._sinks = sinks
        self._queue: queue.Queue[np.ndarray | None] = queue.Queue(maxsize=DEPTH)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._work, name="puma-contact-sinks", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        while (rows := self._queue.get()) is not None:
            if self._error is not None:
                continue  # a sink failed: the loop stops at its next block
            try:
                for sink in self._sinks:
                    sink(rows)
            except BaseException as exc:  # handed to the loop's thread
                self._error = exc

    def submit(self, rows: np.ndarray, last: bool = False) -> None:
        """Queue a block (waiting while DEPTH blocks are queued); it must not change afterwards.
        Before any but the last block, a sink's earlier exception is raised instead; `close`
        returns it after the last."""
        if self._error is not None and not last:
            error, self._error = self._error, None
            raise error
        self._queue.put(rows)

    def close(self) -> BaseException | None:
        """Wait until every queued block is written; the exception a sink raised, if any."""
        self._queue.put(None)
        self._thread.join()
        return self._error
