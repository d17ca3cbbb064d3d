"""One tick of a built-in controller, compiled: what `CompiledController` and the compiled
loop (loop.py) both call.

`controller_compute` is the shared part of every hybrid controller (nominal model at the
measured state, position error (14), x1~' from the measured position's rate, force loop
(41)-(45), hybrid sum (46)) around the kind's own position law; `controller_advance` steps
the states once the saturated torque is known.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from puma_contact.control import arhfpc, smc
from puma_contact.control.arhfpc import arhfpc_advance, arhfpc_position_law
from puma_contact.control.backstepping import backstepping_law
from puma_contact.control.parts.force import fuzzy_gains, integrate_error, pi_force
from puma_contact.control.parts.hybrid import force_torque, position_error
from puma_contact.control.parts.linalg import put
from puma_contact.control.pd import pd_law
from puma_contact.control.smc import sliding_surface, smc_law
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
    SHARED_INTERNALS,
    ControllerParams,
    ControllerState,
    W,
    internal_offsets,
)
from puma_contact.interfaces import ControllerKind
from puma_contact.robot.mjc import MjFunctions
from puma_contact.robot.model import NominalArrays
from puma_contact.robot.nominal import nominal_coriolis, nominal_coriolis_qd, nominal_update

# Where each internal group starts in a kind's internals row, from its declared groups.
ARHFPC_AT = internal_offsets(arhfpc.INTERNALS)
SHARED_AT = internal_offsets(SHARED_INTERNALS)
SMC_AT = internal_offsets(smc.INTERNALS)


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
    if par.kind == ControllerKind.arhfpc:
        arhfpc_position_law(fns, nom, par, st, q, qd, qd_d, qdd_d)
    elif par.kind == ControllerKind.pd:
        pd_law(st.x1_err, st.x1_err_rate, par.pd_kp, par.pd_kd, st.tau_cmd)
    elif par.kind == ControllerKind.smc:
        sliding_surface(st.x1_err, st.x1_err_rate, par.ks1, st.s)
        x2_minus_s = st.work[W.x2_minus_s]
        for i in range(3):
            x2_minus_s[i] = qd[i] - st.s[i]
        coriolis = nominal_coriolis(fns, nom, x2_minus_s, st.work[W.coriolis])
        smc_law(nom.M, coriolis, nom.G, qdd_d, st.x1_err_rate, st.s, par.ks1, par.ks2, st.tau_cmd)
    else:
        coriolis = nominal_coriolis_qd(fns, nom, st.work[W.coriolis])
        backstepping_law(nom.M, coriolis, nom.G, st.x1_err, qd, qd_d, qdd_d, par.kb1, par.kb2, st.tau_cmd)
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
    if par.kind == ControllerKind.arhfpc:
        arhfpc_advance(fns, nom, par, st, applied)
    st.flags[FIRST] = 0.0
    saturated = False
    for i in range(applied.size):
        saturated = saturated or applied[i] != st.tau_cmd[i] + st.force_torque[i]
    force_advance(par, st, saturated)


@njit(cache=True, inline="always")
def controller_internals(par: ControllerParams, st: ControllerState, out: np.ndarray) -> None:
    """Write this tick's internals into `out`, each group where the kind's INTERNALS put it."""
    if par.kind == ControllerKind.arhfpc:
        a = ARHFPC_AT
        put(out, a.x1_err, st.x1_err)
        put(out, a.x2_err, st.x2_err)
        put(out, a.v, st.v)
        put(out, a.d_hat, st.d_hat)
        put(out, a.theta, st.theta)
        for i in range(3):
            total = 0.0
            for w in st.weights[i]:
                total += w * w
            out[a.w_norm + i] = np.sqrt(total)
        out[a.kp] = st.force[KP]
        out[a.ki] = st.force[KI]
        out[a.force_cmd] = st.force[FORCE_CMD]
        for i in range(3):
            out[a.tau_a + i] = par.ka[i] * st.theta[i]  # tau_a of (27), for the next tick
        put(out, a.network, st.network)
        out[a.basis_max] = st.features.max()
    else:
        b = SHARED_AT
        put(out, b.x1_err, st.x1_err)
        put(out, b.x1_err_rate, st.x1_err_rate)
        out[b.force_cmd] = st.force[FORCE_CMD]
        out[b.force_integral] = st.force[INTEGRAL]
        if par.kind == ControllerKind.smc:
            put(out, SMC_AT.s, st.s)
