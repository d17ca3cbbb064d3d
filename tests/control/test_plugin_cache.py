"""A compiled plugin's own functions are cached by the plugin's sources, not by where its
files are (control/plugin_compiled.py): a copy of the plugin elsewhere, as a new install or
test_plugin_compiled.py's site folder is, loads them instead of compiling them again."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from puma_contact.control.plugin_compiled import FUNCTIONS
from puma_contact.settings import control_settings, resolve

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "my_compiled_controller.py"
# The first copy may compile the functions: with test_plugin_compiled.py's tests, which
# share their cache, in one pytest-xdist worker.
pytestmark = pytest.mark.xdist_group("compiled-plugin")


def copy_of_the_example(folder: Path, monkeypatch: pytest.MonkeyPatch) -> type:
    """The example's class, from a copy of its file in `folder`, imported under its own name."""
    folder.mkdir()
    path = folder / EXAMPLE.name
    path.write_bytes(EXAMPLE.read_bytes())
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, path.stem, module)  # the plugin's key reads its module's file
    spec.loader.exec_module(module)
    return module.GravityPDCompiled


def test_a_copy_of_a_compiled_plugin_loads_its_functions_from_the_cache(tmp_path, monkeypatch):
    config = control_settings(resolve(scenario=1))
    copy_of_the_example(tmp_path / "first", monkeypatch)(config)  # compiles the functions, or loads them
    second = copy_of_the_example(tmp_path / "second", monkeypatch)
    second(config)
    for name in FUNCTIONS:
        stats = getattr(second, name).stats
        assert not stats.cache_misses, (name, stats)
        assert sum(stats.cache_hits.values()) == 1, (name, stats)
    assert not list((tmp_path / "second").rglob("*.nb[ic]"))  # nor cached beside the copy
