"""The command line's start: commands that simulate nothing import neither numba nor MuJoCo
(issue 24: about a second of imports before). Checked in a fresh interpreter per command,
by what sys.modules holds after main() returned."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

PROBE = """
import json, sys
from puma_contact.cli import main
try:
    code = main(sys.argv[1:])
except SystemExit as exc:
    code = exc.code
print(json.dumps({"code": code, "loaded": [m for m in ("numba", "mujoco", "numpy") if m in sys.modules]}))
"""


def loaded_after(*argv: str, cwd) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", PROBE, *argv], cwd=cwd, capture_output=True, text=True, timeout=120, check=True
    )
    return json.loads(proc.stdout.splitlines()[-1])


@pytest.mark.parametrize("argv", [("--version",), ("--help",), ("settings",), ("run", "--help")])
def test_commands_without_a_simulation_import_no_numba_mujoco_or_numpy(argv, tmp_path):
    result = loaded_after(*argv, cwd=tmp_path)
    assert result == {"code": 0, "loaded": []}


def test_bad_input_is_told_without_the_simulation_imports(tmp_path):
    result = loaded_after("settings", "--set", "no_such_key=1", cwd=tmp_path)
    assert result == {"code": 2, "loaded": []}
