"""A signal while the command line loads (about a second of imports) is noted here, not a
traceback: main() ends the command with its exit code before anything starts.

The package's first statement holds SIGINT and SIGTERM, the earliest moment any of its code
runs (`python -m puma_contact` and the `puma-contact` script both import the package first).
What comes before, Python's own start and its `site` import, is Python's: there SIGTERM ends
the process by the signal and SIGINT may end it by the signal or with Python's own error.
An importer other than the command line gets its handlers back when the package is loaded,
and a signal noted meanwhile is delivered to them then.
"""

from __future__ import annotations

import os
import signal
import sys

NOTED: list[str] = []
_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_previous: dict[int, object] = {}


def _note(signum: int, _frame: object) -> None:
    NOTED.append(signal.Signals(signum).name)


def hold() -> None:
    """Note SIGINT and SIGTERM from now on (once; a second call keeps the first's record)."""
    if not _previous:
        _previous.update({sig: signal.signal(sig, _note) for sig in _SIGNALS})


def is_command_line() -> bool:
    """Whether this process is `python -m puma_contact` or the `puma-contact` script."""
    args = iter(sys.orig_argv[1:])
    for arg in args:  # the interpreter's own options, then `-m module` or a script
        if arg.startswith("-m"):
            return (arg[2:] or next(args, "")) == "puma_contact"
        if not arg.startswith("-"):
            return os.path.basename(arg) == "puma-contact"
    return False


def release() -> None:
    """Give other importers their handlers back and deliver to them what was noted."""
    if not _previous:
        return
    for sig, handler in _previous.items():
        signal.signal(sig, handler)  # type: ignore[arg-type]
    _previous.clear()
    if NOTED:
        signal.raise_signal(signal.Signals[NOTED.pop(0)])


def handed_over() -> None:
    """The command line's own handlers are in place: the hold has done its job."""
    _previous.clear()
