"""One tick of a built-in controller, compiled: what `CompiledController` and the compiled
loop (loop.py) both call.

`controller_compute` is the shared part of every hybrid controller (nominal model at the
measured state, position error (14), x1~' from the measured position's rate, force loop
(41)-(45), hybrid sum (46)) around the kind's own position law; `controller_advance` steps
the states once the saturated torque is known (the kind's own, then `shared_advance`);
`controller_internals` writes the record's internals. Each calls the kind's function
through a dispatch generated from `interfaces.KIND_TABLE` (`_dispatch`), so no kind is
named here.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

import numpy as np
from numba import njit

from puma_contact.control.parts.force import fuzzy_gains, integrate_error, pi_force
from puma_contact.control.parts.hybrid import force_torque, position_error, shared_internals
from puma_contact.control.state import (
    ERROR,
    FIRST,
    FORCE_CMD,
    HAS_PREV_ERROR,
    INTEGRAL,
    KI,
    KP,
    MEASURED,
    PREV_ERROR,
    ControllerParams,
    ControllerState,
)
from puma_contact.interfaces import KIND_TABLE
from puma_contact.robot.mjc import MjFunctions
from puma_contact.robot.model import NominalArrays
from puma_contact.robot.nominal import nominal_update

# Each kind's module, in id order: its `law`, and, if it has them, `advance` and
# `write_internals` (with `INTERNALS`).
MODULES = tuple(import_module(row.module) for row in KIND_TABLE)


@njit(cache=True, inline="always")
def force_command(par: ControllerParams, st: ControllerState, force: float, force_d: float) -> float:
    """F_z of the PI force loop (41), with fuzzy-scheduled gains (42)-(43) for ARHFPC."""
    error = force - force_d
    if par.fuzzy:
        rate = (error - st.force[PREV_ERROR]) / par.period if st.flags[HAS_PREV_ERROR] else 0.0
        dkp, dki = fuzzy_gains(error, rate, par.error_scale, par.rate_scale, par.dkp_step, par.dki_step)
        st.force[KP], st.force[KI] = par.kp0 + dkp, par.ki0 + dki  # (43)
    st.force[ERROR] = error
    return pi_force(error, st.force[INTEGRAL], st.force[KP], st.force[KI])


@njit(cache=True, inline="always")
def force_advance(par: ControllerParams, st: ControllerState, saturated: bool) -> None:
    """Step the force loop: the integral of (41) (with its anti-windup), the error kept for
    its rate."""
    st.force[PREV_ERROR] = st.force[ERROR]
    st.flags[HAS_PREV_ERROR] = 1.0
    hold = saturated or st.force[MEASURED] <= 0.0
    st.force[INTEGRAL] = integrate_error(
        st.force[INTEGRAL], st.force[ERROR], par.period, par.anti_windup, par.integral_limit, hold
    )


@njit(cache=True, inline="always")
def shared_advance(par: ControllerParams, st: ControllerState, applied: np.ndarray) -> None:
    """Step the shared states, after the kind's own: past the first tick, and the force loop
    (its integral held while the applied torque is not the commanded one, saturated)."""
    st.flags[FIRST] = 0.0
    saturated = False
    for i in range(applied.size):
        saturated = saturated or applied[i] != st.tau_cmd[i] + st.force_torque[i]
    force_advance(par, st, saturated)


@njit(cache=True, inline="always")
def hybrid_begin(
    fns: MjFunctions,
    nom: NominalArrays,
    par: ControllerParams,
    st: ControllerState,
    q: np.ndarray,
    qd: np.ndarray,
    force: float,
    q_d: np.ndarray,
    qd_d: np.ndarray,
    tcp_d: np.ndarray,
    force_d: float,
) -> None:
    """The shared part before a kind's position law: the nominal model at the measured
    state, x1~ (14), x1~' and the force loop's torque (41)-(45) into `st`."""
    nominal_update(fns, nom, q, qd)
    position_error(par.literal, par.cartesian, q, q_d, nom.tcp, tcp_d, nom.jac, st.x1_err)
    # x1~' from the measured position's rate (slip included); on the first tick, from q'.
    for i in range(3):
        if st.flags[FIRST]:
            st.x1_err_rate[i] = qd[i] - qd_d[i]
        else:
            st.x1_err_rate[i] = (q[i] - st.q_prev[i]) / par.period - qd_d[i]
    st.q_prev[:] = q
    st.force[MEASURED] = force
    st.force[FORCE_CMD] = force_command(par, st, force, force_d)
    force_torque(nom.jac, st.force[FORCE_CMD], par.into, st.force_torque)


@njit(cache=True, inline="always")
def hybrid_sum(st: ControllerState, out: np.ndarray) -> np.ndarray:
    """The hybrid sum (46) of the position law's st.tau_cmd and the force loop's torque, into `out`."""
    for i in range(3):
        out[i] = st.tau_cmd[i] + st.force_torque[i]  # (46)
    return out


@njit(cache=True, inline="always")
def _no_law(fns, nom, par, st, q, qd, qd_d, qdd_d):
    """The end of the law's dispatch: no kind has this id."""


@njit(cache=True, inline="always")
def _no_advance(fns, nom, par, st, applied):
    """The end of the advance's dispatch: a kind with no states of its own to step."""


@njit(cache=True, inline="always")
def _shared_internals(par: ControllerParams, st: ControllerState, out: np.ndarray) -> None:
    """The end of the internals' dispatch: a kind whose module declares none records SHARED_INTERNALS."""
    shared_internals(st, out)


def _dispatch(function: str, params: str, end: Any) -> Any:
    """The njit function `kind_FUNCTION(params)`: for `par.kind`, its kind module's `function`,
    or `end` for a kind without one. Its source (SOURCES) is generated from the table, an
    if/elif on the ids as a hand-written dispatch would be, and compiled as this file's, so
    numba caches it here (the cache's key holds every module's source) and inlines it and the
    kinds' functions into the caller. (A chain of one small function per row, each testing one
    id, compiled the loop measurably slower: each link is one more inlining.)"""
    rows = [(kind, getattr(module, function)) for kind, module in enumerate(MODULES) if hasattr(module, function)]
    name = f"kind_{function}"
    lines = [f"def {name}({params}):"]
    for n, (kind, _) in enumerate(rows):
        lines += [
            f"    {'elif' if n else 'if'} par.kind == {kind}:  # {KIND_TABLE[kind].name}",
            f"        THIS_{kind}({params})",
        ]
    lines += ["    else:", f"        END({params})"]
    SOURCES[function] = "\n".join(lines) + "\n"
    names = {"__name__": __name__, "END": end} | {f"THIS_{kind}": this for kind, this in rows}
    exec(compile(SOURCES[function], __file__, "exec"), names)  # our own text, from the table
    return njit(cache=True, inline="always")(names[name])


SOURCES: dict[str, str] = {}  # the generated dispatch functions' source, by function
kind_law = _dispatch("law", "fns, nom, par, st, q, qd, qd_d, qdd_d", _no_law)
kind_advance = _dispatch("advance", "fns, nom, par, st, applied", _no_advance)
kind_internals = _dispatch("write_internals", "par, st, out", _shared_internals)


@njit(cache=True, inline="always")
def controller_compute(
    fns: MjFunctions,
    nom: NominalArrays,
    par: ControllerParams,
    st: ControllerState,
    q: np.ndarray,
    qd: np.ndarray,
    force: float,
    q_d: np.ndarray,
    qd_d: np.ndarray,
    qdd_d: np.ndarray,
    tcp_d: np.ndarray,
    force_d: float,
    out: np.ndarray,
) -> np.ndarray:
    """The commanded torque of this tick (before saturation), into `out`."""
    hybrid_begin(fns, nom, par, st, q, qd, force, q_d, qd_d, tcp_d, force_d)
    kind_law(fns, nom, par, st, q, qd, qd_d, qdd_d)
    return hybrid_sum(st, out)


@njit(cache=True, inline="always")
def controller_advance(
    fns: MjFunctions,
    nom: NominalArrays,
    par: ControllerParams,
    st: ControllerState,
    applied: np.ndarray,
) -> None:
    """Step the states over one control period, told the saturated torque."""
    kind_advance(fns, nom, par, st, applied)
    shared_advance(par, st, applied)


@njit(cache=True, inline="always")
def controller_internals(par: ControllerParams, st: ControllerState, out: np.ndarray) -> None:
    """Write this tick's internals into `out`, each group where the kind's INTERNALS put it."""
    kind_internals(par, st, out)
