"""`python -m puma_contact`. A signal before the CLI has its own handlers (while Python loads
it) ends the command with the CLI's exit code, 130 or 143, and no traceback."""

import signal
import sys


def _stop_early(signum: int, _frame) -> None:
    name = signal.Signals(signum).name
    print(f"puma-contact: stopped by {name} before anything started", file=sys.stderr)
    sys.exit(128 + signum)


for _sig in (signal.SIGINT, signal.SIGTERM):
    signal.signal(_sig, _stop_early)

from puma_contact.cli import main

sys.exit(main())
