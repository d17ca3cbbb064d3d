"""The compile cache's key (_runtime/compile_cache.py) covers the files compiled code can
reach: the compiled tick (experiment/ticks.py) and what it imports, but not the chunking and
threads (experiment/loop.py), the command line or the grids, whose edits keep the cache."""

from __future__ import annotations

from puma_contact._runtime import compile_cache


def test_the_key_holds_the_compiled_tick_and_not_the_python_around_it():
    sources = {p.relative_to(compile_cache._PACKAGE).as_posix() for p in compile_cache.compiled_sources()}
    assert {"experiment/ticks.py", "experiment/plugin_loop.py", "control/compiled.py", "plant/plant.py"} <= sources
    outside = {"experiment/loop.py", "experiment/runner.py", "cli/__init__.py", "grid/compare.py", "api.py"}
    assert not sources & outside, sources & outside
