"""The command line's start: commands that simulate nothing import neither numba nor MuJoCo
(issue 24: about a second of imports before). Checked in a fresh interpreter per command,
by what sys.modules holds after main() returned."""

from __future__ import annotations

import ast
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


def _walked_imports(path):
    """The reference: every import node of the whole file's tree."""
    from puma_contact._runtime import compile_cache as _compile_cache

    original = _compile_cache._import_statements
    try:
        _compile_cache._import_statements = lambda source: list(ast.walk(ast.parse(source)))
        return _compile_cache._imports(path)
    finally:
        _compile_cache._import_statements = original


def test_the_compile_keys_import_scan_finds_what_the_whole_tree_holds(tmp_path, monkeypatch):
    from puma_contact._runtime import compile_cache as _compile_cache

    for path in sorted(_compile_cache._PACKAGE.rglob("*.py")):
        # never an import missed; a docstring's example import may count too (a larger key is safe)
        assert _walked_imports(path) <= _compile_cache._imports(path), path
    package = tmp_path / "puma_contact"
    (package / "sub").mkdir(parents=True)
    for name in ("a", "b", "c", "d", "sub/__init__", "sub/e"):
        (package / f"{name}.py").write_text("")
    (package / "main.py").write_text(
        "from puma_contact import (\n    a,\n    b,\n)\n\n\n"
        "def f():\n    from .sub import e\n    import puma_contact.c as c\n"
    )
    # a docstring's line that reads as an import, a parenthesis in a comment: the whole tree
    (package / "tricky.py").write_text(
        '"""A docstring:\nimport of nothing.\n"""\nfrom puma_contact import (\n    a,  # see (b)\n    d,\n)\n'
    )
    monkeypatch.setattr(_compile_cache, "_PACKAGE", package)

    def found(name):
        return {p.relative_to(package).as_posix() for p in _compile_cache._imports(package / name)}

    assert found("main.py") == {"a.py", "b.py", "c.py", "sub/__init__.py", "sub/e.py"}
    assert found("tricky.py") == {"a.py", "d.py"}
