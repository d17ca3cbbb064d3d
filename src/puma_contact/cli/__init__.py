"""The `puma-contact` command: `main` parses the command line (parser.py) and runs its command
(commands.py).

Bad input exits with code 2 and one line naming the setting; a run that ends in a fault
exits with 3, one stopped by SIGINT or SIGTERM with 130 or 143.
"""

from __future__ import annotations

import signal
import sys

from puma_contact._runtime import early as _early

_early.hold()  # a signal during the imports below is noted: main() ends the command with its code

import os

from puma_contact.cli.commands import EXIT_INTERRUPTED, EXIT_USAGE, _stopped_before_start, cmd_info, cmd_replay
from puma_contact.cli.parser import build_parser
from puma_contact.interfaces import EXIT_CODES, StopRequest, install_stop_handlers
from puma_contact.recording.targets import STUCK_OUTPUTS
from puma_contact.settings import SettingsError

if not _early.is_command_line():  # importers other than the command line keep their own handlers
    _early.release()


def main(argv: list[str] | None = None) -> int:
    code = _main(argv)
    if STUCK_OUTPUTS:  # every file of ours is closed by now
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def _main(argv: list[str] | None) -> int:
    # SIGINT/SIGTERM stop runs at their next tick; a signal during the imports counts too.
    install_stop_handlers()
    _early.handed_over()
    if _early.NOTED:
        StopRequest.request(_early.NOTED[0])
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command line, for provenance
    if StopRequest.signal_name:
        return _stopped_before_start()
    if args.func in (cmd_replay, cmd_info):  # no run to stop: a signal ends them at once
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, lambda signum, _frame: sys.exit(EXIT_CODES["SIGTERM"]))
    try:
        return args.func(args)
    except SettingsError as exc:
        print(f"puma-contact: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("puma-contact: stopped by SIGINT", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
