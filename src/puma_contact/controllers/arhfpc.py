"""ARHFPC, the paper's adaptive robust hybrid force/position controller (section III).

Per tick (EXPERIMENT.md section 7): x1~ (14), virtual control (16), command filter (18),
x2~ (19), RBF network (10)-(12), position law (24), ADS (26)-(27), observer (31), fuzzy PI
force loop (42)-(45), hybrid sum (46). States advance once per tick after the saturated
torque is known: the filter exactly, the ADS linearly implicitly, the rest by forward Euler.
The tick itself is `arhfpc_position_law` and `arhfpc_advance`, called by
controllers/compiled.py.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from puma_contact.controllers.state import FILTER_STARTED, MEASURED, OBSERVER_STARTED, ControllerParams, ControllerState
from puma_contact.filters import filter_rate, low_pass_filter
from puma_contact.linalg import matvec, solve3
from puma_contact.mjc import MjFunctions
from puma_contact.model import NominalArrays, nominal_coriolis, nominal_coriolis_qd
from puma_contact.observers import MDO, disturbance_observer, mdo_rate, observer_signal, standard_rate
from puma_contact.rbf import adaptive_law, rbf_features
from puma_contact.saturation import auxiliary_saturation_system

INTERNALS = (
    ("x1_err", 3),
    ("x2_err", 3),
    ("v", 3),
    ("d_hat", 3),
    ("theta", 3),
    ("w_norm", 3),
    ("kp", 1),
    ("ki", 1),
    ("force_cmd", 1),
    ("tau_a", 3),
    ("network", 3),
    ("basis_max", 1),
)


@njit(cache=True)
def virtual_control(x1_err: np.ndarray, qd_d: np.ndarray, d_hat: np.ndarray, k1: np.ndarray) -> np.ndarray:
    """alpha = -K1 x1~ + x_d' - d^, paper (16)."""
    return -k1 * x1_err + qd_d - d_hat


@njit(cache=True)
def position_law(
    coriolis_v: np.ndarray,
    gravity: np.ndarray,
    inertia_vdot: np.ndarray,
    x1_err: np.ndarray,
    x2_err: np.ndarray,
    k2: np.ndarray,
    network: np.ndarray,
) -> np.ndarray:
    """tau_s = C0 v + G0 + M0 v' - x1~ - K2 x2~ + W^T S(Z), paper (24)."""
    return coriolis_v + gravity + inertia_vdot - x1_err - k2 * x2_err + network


@njit(cache=True, inline="always")
def arhfpc_position_law(
    fns: MjFunctions,
    nom: NominalArrays,
    par: ControllerParams,
    st: ControllerState,
    q: np.ndarray,
    qd: np.ndarray,
    qd_d: np.ndarray,
    qdd_d: np.ndarray,
) -> np.ndarray:
    """tau_c = tau_s + Ka theta (24), (27) of this tick, from x1~ and x1~' already in `st`."""
    signal = observer_signal(par.observer, par.observer_gain, q, st.x1_err_rate)
    if st.flags[OBSERVER_STARTED] == 0.0:
        st.delta[:] = -signal
        st.flags[OBSERVER_STARTED] = 1.0
    st.d_hat[:] = disturbance_observer(st.delta, signal)
    st.alpha[:] = virtual_control(st.x1_err, qd_d, st.d_hat, par.k1)
    if st.flags[FILTER_STARTED] == 0.0:
        st.v_state[:] = st.alpha
        st.flags[FILTER_STARTED] = 1.0
    st.v[:] = st.v_state
    v_dot = filter_rate(st.v, st.alpha, par.t0)
    st.x2_err[:] = qd - st.v  # (19)
    z = np.concatenate((q, qd, st.v, v_dot)) * par.rbf_scale  # (23), scaled if normalised (D20)
    st.features[:] = rbf_features(z, par.centres, par.rbf_width)
    st.network[:] = matvec(st.weights, st.features)
    tau_s = position_law(
        nominal_coriolis(fns, nom, st.v),
        nom.G,
        matvec(nom.M, v_dot),
        st.x1_err,
        st.x2_err,
        par.k2,
        st.network,
    )
    st.qd[:] = qd
    st.qdd_d[:] = qdd_d
    return tau_s + par.ka * st.theta  # (27)


@njit(cache=True, inline="always")
def arhfpc_advance(
    fns: MjFunctions,
    nom: NominalArrays,
    par: ControllerParams,
    st: ControllerState,
    applied: np.ndarray,
) -> None:
    """Step the ADS (26), the weights (25), the observer (31) and the filter (18)."""
    # The hybrid torque is outside tau_c, so the saturation excess of (26) is measured
    # against the whole commanded torque: dtau = sat(tau) - tau.
    delta_tau = applied - (st.tau_cmd + st.force_torque)
    st.theta[:] = auxiliary_saturation_system(st.theta, st.x2_err, delta_tau, par.k0, par.omega, par.period)
    st.weights[:, :] += par.period * adaptive_law(st.weights, st.features, st.x2_err, par.adaptation_gain, par.leakage)
    # Observer model term (D8): Gamma = -M0^-1 (C0 q' + G0) - x_d'', Psi tau with the
    # applied torque plus the measured wall reaction's joint torque J^T (0, 0, -into lambda).
    if par.observer == MDO:
        gamma = -solve3(nom.M, nominal_coriolis_qd(fns, nom) + nom.G) - st.qdd_d
        psi_tau = solve3(nom.M, applied - par.into * st.force[MEASURED] * nom.jac[2])
        rate = mdo_rate(par.observer_gain, gamma, psi_tau, st.d_hat)
    else:
        rate = standard_rate(par.observer_gain, st.qd, st.d_hat)
    st.delta[:] = st.delta + par.period * rate
    st.v_state[:] = low_pass_filter(st.v_state, st.alpha, par.decay)
