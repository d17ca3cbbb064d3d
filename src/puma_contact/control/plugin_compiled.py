"""Compiled plugins: a controller from outside the package whose tick runs inside the
compiled loop, like a built-in's, instead of on the Python path.

A compiled plugin subclasses `CompiledPlugin` and declares, like a built-in kind:
- `make_params(config)`: its parameters, a named tuple (the built-ins' `ControllerParams`, built
  by `state.controller_params`, or a tuple of its own), from the run's control section;
- `make_state(params)` and `reset_state(state, params)`: its state, a named tuple of arrays
  changed in place (a tuple of its own may hold a `ControllerState` to reuse the shared
  parts of control/compiled.py);
- `internal_groups`: (label, size) of what `internals` writes, in record order;
- three numba-compiled (`njit`) functions with the signatures of control/compiled.py's
  `controller_compute`, `controller_advance` and `controller_internals`:
      compute_fn(fns, nom, par, st, q, qd, force, q_d, qd_d, qdd_d, tcp_d, force_d, out) -> out
      advance_fn(fns, nom, par, st, applied) -> None
      internals_fn(par, st, out) -> None
  (`compute`, `advance` and `internals` are the controller's methods, which call them.)
The compiled loop is specialised for the plugin (experiment/plugin_loop.py), and it inlines
the three functions (declared `inline="always"`, as the built-ins' are): they are not
compiled on their own for it. When the controller is built, each is only typed and checked
for the loop's argument types (numba's pipeline up to, not including, code generation,
which is most of a compile's time), so a function that does not type, or takes other
arguments, is one line (a SettingsError) before the run. The loop is cached keyed by the
plugin's sources (`plugin_key`), not by where its files are: a plugin installed again or
elsewhere loads it instead of compiling it again. The three functions, when called from
Python (`compute`, `advance`, `internals`), are compiled then, and cached under the same
key.
"""

from __future__ import annotations

import hashlib
import inspect
import sys
from pathlib import Path
from typing import Any

import numpy as np
from numba import typeof
from numba.core import compiler, compiler_machinery, typed_passes
from numba.core.compiler_lock import global_compiler_lock
from numba.core.dispatcher import Dispatcher

from puma_contact._runtime.compile_cache import PLUGIN_KEY
from puma_contact.control.base import CompiledController, nominal_model
from puma_contact.interfaces import Measurement
from puma_contact.robot.model import N_JOINTS
from puma_contact.settings import ControlSettings, SettingsError
from puma_contact.tasks.tasks import Reference

FUNCTIONS = ("compute_fn", "advance_fn", "internals_fn")  # what a compiled plugin defines


def _first_line(exc: BaseException) -> str:
    """The informative line of a numba error (its first lines name the pipeline step)."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    useful = [line for line in lines if not line.startswith(("Failed in", "During:", "File ", "^"))]
    return f"{type(exc).__name__}: {(useful or lines or [''])[0]}"


@compiler_machinery.register_pass(mutates_CFG=False, analysis_only=True)
class _Typed(compiler_machinery.FunctionPass):
    """The last pass of `_TypesOnly`: the function is typed and checked, and nothing is generated."""

    _name = "puma_contact_typed"

    def __init__(self) -> None:  # numba's passes declare it abstract
        super().__init__()

    def run_pass(self, state: Any) -> bool:
        state.cr = state.return_type  # what compile_extra returns: the pipeline ends here
        return False


class _TypesOnly(compiler.CompilerBase):
    """numba's nopython pipeline without its code generation: the untyped passes (with the
    inlining of `inline="always"` callees, as in the loop), the typed passes (typing,
    rewrites) and the check for unsupported features (such as a global list); no lowering."""

    def define_pipelines(self) -> list:
        builder = compiler.DefaultPassBuilder
        pm = builder.define_untyped_pipeline(self.state)
        pm.passes.extend(builder.define_typed_pipeline(self.state).passes)
        pm.add_pass(
            typed_passes.NoPythonSupportedFeatureValidation, "ensure features that are in use are in a valid form"
        )
        pm.add_pass(_Typed, "stop before lowering")
        pm.finalize()
        return [pm]


_TYPED: set[tuple[Dispatcher, tuple]] = set()  # (function, argument types) checked in this process


def type_check(fn: Dispatcher, args: tuple) -> None:
    """Type `fn` for the types of `args` as its own compile would, without generating code:
    an error it would meet before lowering (a missing attribute, a wrong number of
    arguments, an unsupported feature) raises as it would there. Once per process for each
    function and argument types: every run, episode or trial builds its controller."""
    types = tuple(typeof(a) for a in args)
    if (fn, types) in _TYPED:
        return
    target = fn.targetdescr  # type: ignore[attr-defined]  # set by numba's CPU dispatcher
    flags = compiler.Flags()
    target.options.parse_as_flags(flags, fn.targetoptions)
    with global_compiler_lock:  # as the dispatcher's own compile holds it
        compiler.compile_extra(
            target.typing_context, target.target_context, fn.py_func,
            args=types, return_type=None, flags=flags, locals=fn.locals, pipeline_class=_TypesOnly,
        )  # fmt: skip
    _TYPED.add((fn, types))


def plugin_sources(cls: type[CompiledPlugin]) -> list[Path]:
    """The files of the modules that define the plugin's class and its three functions."""
    modules = {cls.__module__} | {getattr(cls, name).py_func.__module__ for name in FUNCTIONS}
    files = {Path(inspect.getfile(sys.modules[m])).resolve() for m in modules}
    return sorted(files)


def plugin_key(cls: type[CompiledPlugin]) -> str:
    """The plugin's name and the hash of its sources: a folder name of the compile cache."""
    digest = hashlib.sha256(f"{cls.__module__}.{cls.__qualname__}".encode())
    for path in plugin_sources(cls):  # their contents, not where they are: a copy loads
        digest.update(path.read_bytes())
    return f"{cls.name}-{digest.hexdigest()[:16]}"


class CompiledPlugin(CompiledController):
    """The base of a compiled plugin; see the module's docstring for what a subclass declares."""

    name = "compiled_plugin"
    params: Any  # the plugin's own named tuples (make_params, make_state)
    state: Any
    compute_fn: Dispatcher  # njit functions, set by the subclass
    advance_fn: Dispatcher
    internals_fn: Dispatcher

    @staticmethod
    def make_params(config: ControlSettings) -> tuple:
        raise NotImplementedError

    @staticmethod
    def make_state(params: tuple) -> tuple:
        raise NotImplementedError

    @staticmethod
    def reset_state(state: tuple, params: tuple) -> None:
        raise NotImplementedError

    def __init__(self, config: ControlSettings) -> None:
        self.nominal = nominal_model(config)
        self.period = config.control_period
        self.params = type(self).make_params(config)
        self.state = type(self).make_state(self.params)
        self.reset()
        self._check()

    def _check(self) -> None:
        """Type and check the three functions for the loop's argument types: a wrong one is one line."""
        nom, vector = self.nominal, np.zeros(N_JOINTS)
        args = {
            "compute_fn": (nom.fns, nom.arrays, self.params, self.state, vector, vector, 0.0)
            + (vector, vector, vector, vector, 0.0, vector),
            "advance_fn": (nom.fns, nom.arrays, self.params, self.state, vector),
            "internals_fn": (self.params, self.state, np.zeros(self.internals_size)),
        }
        functions: dict[str, Dispatcher] = {}
        for name in args:
            fn = getattr(type(self), name, None)
            if not isinstance(fn, Dispatcher):
                raise SettingsError(f"{name} must be a numba njit function, not a {type(fn).__name__}")
            functions[name] = fn
        key = plugin_key(type(self))
        for name, fn in functions.items():
            if getattr(fn.py_func, PLUGIN_KEY, None) != key:
                # numba would cache a file outside the package in that file's own folder: in
                # a new install or a copy of the plugin, they would compile again
                setattr(fn.py_func, PLUGIN_KEY, key)  # read by the cache's locator, so set first
                fn.enable_caching()
            try:
                type_check(fn, args[name])
            except Exception as exc:  # numba's typing and IR errors
                raise SettingsError(f"{name} does not compile for the loop's arguments ({_first_line(exc)})") from None

    def reset(self) -> None:
        type(self).reset_state(self.state, self.params)

    # Called from Python (tests, the Python API), the very functions the loop runs.
    def compute(self, meas: Measurement, ref: Reference) -> np.ndarray:
        nom = self.nominal
        return type(self).compute_fn(
            nom.fns, nom.arrays, self.params, self.state, meas.q, meas.qd, meas.force,
            ref.q, ref.qd, ref.qdd, ref.tcp, ref.force, np.empty(N_JOINTS),
        )  # fmt: skip

    def advance(self, applied: np.ndarray) -> None:
        type(self).advance_fn(self.nominal.fns, self.nominal.arrays, self.params, self.state, applied)

    def internals(self) -> np.ndarray:
        out = np.empty(self.internals_size)
        type(self).internals_fn(self.params, self.state, out)
        return out
