"""`python -m puma_contact`. The package's first statement has already taken SIGINT and SIGTERM
(puma_contact/_runtime/early.py): a signal while the CLI loads ends it with 130 or 143, no traceback."""

import sys

from puma_contact.cli import main

sys.exit(main())
