"""What crosses the layers: the measurement a controller sees, the fault that ends a run,
the stop request of a signal, and the contract of a sink (a recorder or viewer of blocks of
record rows) with the status it is closed with.

They live below the plant, the controllers and the recorders, so that a controller needs no
import of the plant to read its sensors, and a recorder or viewer none of the loop to stop.
"""

from __future__ import annotations

import signal
from typing import TYPE_CHECKING, NamedTuple, Protocol

if TYPE_CHECKING:  # the command line's start imports this module: no numpy for annotations
    import numpy as np

EXIT_CODES = {"SIGINT": 130, "SIGTERM": 143}  # a command stopped by a signal: 128 + its number


class Measurement(NamedTuple):
    """What a controller may know: time, encoder angles (slip included), joint rates, force.

    A named tuple: made once per tick, it must be cheap to build."""

    t: float
    q: np.ndarray
    qd: np.ndarray
    force: float


class RunStatus(NamedTuple):
    """How a run ended, as its sinks are closed with it (and the MCAP file's /run/status)."""

    status: str  # completed | fault | interrupted | error | truncated (a replayed recording cut short)
    reason: str  # "" for completed
    sim_time: float  # s simulated
    ticks: int
    detail: str = ""  # the traceback of a Python controller that raised, if one did


class Sink(Protocol):
    """A recorder or viewer of a run: takes every block of record rows, in order (the last
    may be short or empty; it must not change them), then is closed once with the run's
    status. `close` returns a note for the user (a viewer that could not be reached, a
    recording cut short), or None."""

    def __call__(self, block: np.ndarray, /) -> None: ...

    def close(self, status: RunStatus) -> str | None: ...


class RunFault(RuntimeError):
    """The simulation reached a state from which the run cannot go on."""


class StopRequest:
    """Set from a signal handler; the loop stops at the next chunk of ticks (and a served
    viewer stream closes)."""

    signal_name: str | None = None

    @classmethod
    def request(cls, name: str) -> None:
        cls.signal_name = name


def install_stop_handlers() -> None:
    """SIGINT and SIGTERM ask the running loop to stop at its next chunk (and close its files)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _frame: StopRequest.request(signal.Signals(signum).name))
