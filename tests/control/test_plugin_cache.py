"""A compiled plugin's loop is cached by the plugin's sources, not by where its files are
(control/plugin_compiled.py, experiment/plugin_loop.py): a copy of the plugin elsewhere, as
a new install or test_plugin_compiled.py's site folder is, loads it instead of compiling it
again. Building the plugin types its three functions and compiles none of them: the loop
inlines them."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from puma_contact.control.plugin_compiled import FUNCTIONS
from puma_contact.experiment.loop import Experiment
from puma_contact.plugins import register_controller
from puma_contact.settings import control_settings, resolve

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "my_compiled_controller.py"
# The first copy may compile the loop: with test_plugin_compiled.py's tests, which share
# its cache, in one pytest-xdist worker.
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


def test_a_copy_of_a_compiled_plugin_loads_its_loop_from_the_cache(tmp_path, monkeypatch):
    loops = []
    for folder in ("first", "second"):
        cls = copy_of_the_example(tmp_path / folder, monkeypatch)
        name = register_controller(cls, f"gravity_pd_{folder}")
        exp = Experiment(resolve(scenario=1, overrides={"controller": name, "duration": 0.002}))
        assert exp.simulate().status == "completed"  # the first compiles the loop, or loads it
        loops.append(exp._run_ticks)
    assert loops[0] is not loops[1]  # one loop per plugin class, as two installs have
    stats = loops[1].stats
    assert not stats.cache_misses, stats
    assert sum(stats.cache_hits.values()) == 1, stats


def test_building_a_compiled_plugin_types_its_functions_and_compiles_none(tmp_path, monkeypatch):
    cls = copy_of_the_example(tmp_path / "copy", monkeypatch)
    cls(control_settings(resolve(scenario=1)))
    for name in FUNCTIONS:
        assert not getattr(cls, name).overloads, name  # the loop inlines them: no code of their own
