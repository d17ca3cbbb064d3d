"""The loop's helper thread: the metrics, the block sinks (recorders, viewers) and the
next chunk's references run beside the loop.

Encoding, compressing and writing a block of ticks costs about as much as simulating it,
and the references and metrics of a chunk cost a fifth of it. The compiled loop releases
the GIL, so a second thread does that work for block k while the loop simulates block
k + 1. The jobs run in the order they were given: every block reaches the tally (the
metrics) and then every sink, in order. References asked for ahead that the thread has not
started when the loop needs them are computed by the loop itself: behind a slow block
(Rerun's static scene, a 5 s batch) the loop waited for them up to tens of ms on a busy
machine (benchmarks/timeline.py, "wait: next references"). A block handed over must not change afterwards
(the loop hands over a copy of its buffer). A sink's exception is kept and raised in the
loop's thread at the next block or at the end, so a full disk still ends the run as a
fault, one block later than the write that failed; the tally still sees every block.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

import numpy as np

BlockSink = Callable[[np.ndarray], None]
DEPTH = 2  # jobs waiting for the thread before the loop waits for it


class Ahead(Future):
    """The result of fn(*args), queued for the sinks' thread; `result()` computes it in the
    caller's thread instead if that thread has not started it (same function, same numbers)."""

    def __init__(self, fn: Callable[..., Any], args: tuple) -> None:
        super().__init__()
        self.call = fn, args

    def result(self, timeout: float | None = None) -> Any:
        if self.cancel():  # still queued: the job will skip it
            fn, args = self.call
            return fn(*args)
        return super().result(timeout)


class BackgroundSinks:
    """Feeds blocks to `tally` and `sinks` from a worker thread, and computes what the loop
    asks for ahead (`prefetch`); `close()` waits for the last job."""

    def __init__(self, sinks: tuple[BlockSink, ...], tally: BlockSink | None = None) -> None:
        self._sinks = sinks
        self._tally = tally
        self._queue: queue.Queue[Callable[[], None] | None] = queue.Queue(maxsize=DEPTH)
        self._failed = False  # a sink raised: no sink gets another block
        self._error: BaseException | None = None  # what it raised, until the loop takes it
        self._thread = threading.Thread(target=self._work, name="puma-contact-sinks", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        while (job := self._queue.get()) is not None:
            job()

    def _write(self, rows: np.ndarray) -> None:
        if self._tally is not None:
            self._tally(rows)
        if self._failed:
            return  # the loop stops at its next block
        try:
            for sink in self._sinks:
                sink(rows)
        except BaseException as exc:  # handed to the loop's thread
            self._failed, self._error = True, exc

    def submit(self, rows: np.ndarray, last: bool = False) -> None:
        """Queue a block (waiting while DEPTH jobs are queued); it must not change afterwards.
        After any but the last block, a sink's earlier exception is raised (the tally still
        gets the block); `close` returns it after the last."""
        self._queue.put(lambda: self._write(rows))
        if self._error is not None and not last:
            error, self._error = self._error, None
            raise error

    def prefetch(self, fn: Callable[..., Any], *args: Any) -> Ahead:
        """Queue fn(*args) after the jobs queued before; its result (or exception) comes in
        the future (`Ahead`). The thread holds the GIL while fn runs, so fn should be short."""
        future = Ahead(fn, args)

        def job() -> None:
            if not future.set_running_or_notify_cancel():  # the loop computed it already
                return
            try:
                future.set_result(fn(*args))
            except BaseException as exc:  # for the loop's thread, when it takes the result
                future.set_exception(exc)

        self._queue.put(job)
        return future

    def close(self) -> BaseException | None:
        """Wait until every queued job is done; the exception a sink raised, if any."""
        self._queue.put(None)
        self._thread.join()
        return self._error
