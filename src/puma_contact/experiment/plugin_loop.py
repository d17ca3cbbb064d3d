"""The compiled loop specialised for a compiled plugin (control/plugin_compiled.py).

`run_ticks` calls `controller_compute`, `controller_advance` and `controller_internals` by
name; for a plugin, a copy of it whose globals name the plugin's functions instead is
compiled, so numba inlines or calls them directly, as it does the built-ins' (no function
pointer between them). The copy is cached on disk in a folder keyed by the package's
sources and by the sources of the plugin's modules (`plugin_key`, _runtime/compile_cache.py):
an edited plugin compiles again, an unchanged one loads.
"""

from __future__ import annotations

import types
from typing import Any

from numba import njit

from puma_contact._runtime.compile_cache import PLUGIN_KEY
from puma_contact.control.base import HybridController
from puma_contact.control.plugin_compiled import FUNCTIONS, CompiledPlugin, plugin_key

NAMES = dict(zip(FUNCTIONS, ("controller_compute", "controller_advance", "controller_internals"), strict=True))


def ticks_for(run_ticks: Any, controller: HybridController) -> Any:
    """The compiled loop that runs `controller`: `run_ticks` itself for a built-in one."""
    if not isinstance(controller, CompiledPlugin):
        return run_ticks
    cls = type(controller)
    if cls not in _LOOPS:
        _LOOPS[cls] = _specialised(run_ticks, cls)
    return _LOOPS[cls]


_LOOPS: dict[type, Any] = {}  # per plugin class, for this process


def _specialised(run_ticks: Any, cls: type[CompiledPlugin]) -> Any:
    base = run_ticks.py_func
    names = dict(base.__globals__) | {NAMES[name]: getattr(cls, name) for name in FUNCTIONS}
    copy = types.FunctionType(base.__code__, names, base.__name__, base.__defaults__, base.__closure__)
    copy.__qualname__ = f"{base.__qualname__}_{cls.name}"  # the cache's file name
    copy.__doc__, copy.__annotations__ = base.__doc__, base.__annotations__
    setattr(copy, PLUGIN_KEY, plugin_key(cls))  # read by the cache's locator, so set first
    options = {k: v for k, v in run_ticks.targetoptions.items() if k != "nopython"}  # njit's already
    return njit(cache=True, **options)(copy)
