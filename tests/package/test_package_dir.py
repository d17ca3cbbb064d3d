"""`import puma_contact` is light, and its lazy API is visible to dir() and tab completion."""

from __future__ import annotations

import subprocess
import sys

import puma_contact
from puma_contact import api


def test_dir_lists_the_api():
    names = dir(puma_contact)
    assert set(api.__all__) <= set(names)
    assert set(puma_contact._API) == set(api.__all__) - {"__version__"}  # the lazy names are the API's
    assert "run" in names and "__version__" in names
    assert names == sorted(names)


CHECK = """
import sys
import puma_contact
heavy = sorted(m for m in ("numba", "mujoco", "numpy", "puma_contact.api") if m in sys.modules)
print(",".join(heavy) or "none")
"""


def test_import_does_not_load_numba_or_mujoco():
    """A fresh process: the API (and with it numba and MuJoCo) loads on first use only."""
    out = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True, check=True, timeout=120)
    assert out.stdout.strip() == "none"
