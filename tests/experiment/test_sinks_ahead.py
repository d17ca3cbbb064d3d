"""References asked for ahead (BackgroundSinks.prefetch) that the sinks' thread has not
started when the loop needs them are computed by the loop itself, not waited for behind a
slow block; the thread then skips them."""

import threading

import numpy as np

from puma_contact.experiment.sinks import BackgroundSinks


def test_the_loop_computes_references_queued_behind_a_slow_block():
    release = threading.Event()
    calls: list[str] = []

    def slow_sink(rows: np.ndarray) -> None:
        release.wait(timeout=10.0)  # until the loop has its references (the upper bound only if it waits)

    def references(n: int) -> int:
        calls.append(threading.current_thread().name)
        return 2 * n

    helper = BackgroundSinks((slow_sink,))
    helper.submit(np.zeros((1, 1)))
    ahead = helper.prefetch(references, 21)
    assert ahead.result() == 42
    computed_while_blocked = not release.is_set()
    release.set()
    assert helper.close() is None
    assert computed_while_blocked
    assert calls == [threading.current_thread().name]  # once, in the caller's thread


def test_references_the_thread_computed_come_from_it():
    helper = BackgroundSinks(())
    names: list[str] = []
    ahead = helper.prefetch(lambda: names.append(threading.current_thread().name) or 7)
    assert helper.close() is None  # the thread has run every job
    assert ahead.result() == 7
    assert names == ["puma-contact-sinks"]
