"""ARHFPC, the paper's adaptive robust hybrid force/position controller (section III).

Per tick (EXPERIMENT.md section 7): x1~ (14), virtual control (16), command filter (18),
x2~ (19), RBF network (10)-(12), position law (24), ADS (26)-(27), observer (31), fuzzy PI
force loop (42)-(45), hybrid sum (46). States advance once per tick after the saturated
torque is known: the filter exactly, the ADS linearly implicitly, the rest by forward Euler.
The tick itself is `law`, `advance` and `write_internals`, which control/compiled.py calls
for this kind.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any, NamedTuple

import numpy as np
from numba import njit

from puma_contact.control.parts.filters import filter_decay, filter_rate, low_pass_filter
from puma_contact.control.parts.linalg import matvec, put, solve3
from puma_contact.control.parts.observers import disturbance_observer, mdo_rate, observer_signal, standard_rate
from puma_contact.control.parts.rbf import adaptive_law, diagonal_centres, rbf_features
from puma_contact.control.parts.saturation import auxiliary_saturation_system
from puma_contact.control.state import FORCE_CMD, KI, KP, MEASURED, Joints, internal_offsets, rbf_input_scale, slots
from puma_contact.interfaces import Observer
from puma_contact.robot.mjc import MjFunctions
from puma_contact.robot.model import NominalArrays
from puma_contact.robot.nominal import nominal_coriolis, nominal_coriolis_qd
from puma_contact.settings import ControlSettings

if TYPE_CHECKING:  # built from the kinds' `Params` and `State`, this one's included
    from puma_contact.control.state import ControllerParams, ControllerState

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
AT = internal_offsets(INTERNALS)

# Rows of State.arhfpc_work: the tick's intermediate 3-vectors, one row each (no meaning
# between ticks): the position law's, then its advance's.
W = slots(("signal", "v_dot", "coriolis_v", "inertia_v_dot", "tau_s", "delta_tau", "gamma", "psi_tau", "rate"))
FILTER_STARTED, OBSERVER_STARTED = range(2)  # slots of State.started (1.0 = true)


class Params(NamedTuple):
    """ARHFPC's own fields of `ControllerParams` (Table 1); its fuzzy force loop's are shared."""

    k0: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    ka: np.ndarray
    t0: float
    decay: float  # exp(-T / T0) of the command filter (18)
    omega: float
    observer: int  # a interfaces.Observer
    observer_gain: np.ndarray
    centres: np.ndarray  # (l,) RBF centres on the diagonal
    rbf_scale: np.ndarray  # (12,) multiplies Z = [q, q', v, v'] before the basis (1 when raw, D20)
    rbf_width: float
    adaptation_gain: float
    leakage: float


class State(NamedTuple):
    """ARHFPC's own fields of `ControllerState`, each of its shape (`state.Joints`: one entry
    per joint; "centres": one per RBF node)."""

    started: Annotated[np.ndarray, 2]  # FILTER_STARTED, OBSERVER_STARTED
    alpha: Joints  # virtual control (16)
    v: Joints  # filter output of this tick (18)
    v_state: Joints  # filter state, advanced
    x2_err: Joints  # (19)
    theta: Joints  # ADS (26)
    delta: Joints  # observer state (31)
    d_hat: Joints  # observer estimate (31)
    qd: Joints  # q' of this tick
    qdd_d: Joints  # x_d'' of this tick
    weights: Annotated[np.ndarray, 3, "centres"]  # RBF weights (25)
    features: Annotated[np.ndarray, "centres"]  # S(Z) of this tick
    network: Joints  # W^T S(Z) of this tick
    z: Annotated[np.ndarray, 12]  # the network's input Z = [q, q', v, v'] of this tick
    weight_rate: Annotated[np.ndarray, 3, "centres"]  # W' of (25)
    arhfpc_work: Annotated[np.ndarray, len(W), 3]  # the tick's intermediate vectors, rows W


def params(config: ControlSettings) -> dict[str, Any]:
    """ARHFPC's own fields of `ControllerParams` (Table 1): the fuzzy force loop (42)-(44)
    with its own Kp0, Ki0, and the position law's gains, filter, ADS, observer and network."""
    p = config.arhfpc

    def arr(x: object) -> np.ndarray:
        return np.array(x, dtype=float)

    return dict(
        fuzzy=True,
        kp0=p.kp0,
        ki0=p.ki0,
        error_scale=p.fuzzy_error_scale,
        rate_scale=p.fuzzy_rate_scale,
        dkp_step=p.dkp_step,
        dki_step=p.dki_step,
        k0=arr(p.k0),
        k1=arr(p.k1),
        k2=arr(p.k2),
        ka=arr(p.ka),
        t0=p.t0,
        decay=filter_decay(p.t0, config.control_period),
        omega=p.omega,
        observer=int(Observer[p.observer]),
        observer_gain=arr(p.observer_gain),
        centres=diagonal_centres(p.rbf_nodes, *p.rbf_range),
        rbf_scale=rbf_input_scale(p),
        rbf_width=p.rbf_width,
        adaptation_gain=p.adaptation_gain,
        leakage=p.leakage,
    )


@njit(cache=True)
def virtual_control(
    x1_err: np.ndarray, qd_d: np.ndarray, d_hat: np.ndarray, k1: np.ndarray, out: np.ndarray | None = None
) -> np.ndarray:
    """alpha = -K1 x1~ + x_d' - d^, paper (16)."""
    if out is None:
        out = np.empty(x1_err.size)
    for i in range(x1_err.size):
        out[i] = -k1[i] * x1_err[i] + qd_d[i] - d_hat[i]
    return out


@njit(cache=True)
def position_law(
    coriolis_v: np.ndarray,
    gravity: np.ndarray,
    inertia_vdot: np.ndarray,
    x1_err: np.ndarray,
    x2_err: np.ndarray,
    k2: np.ndarray,
    network: np.ndarray,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """tau_s = C0 v + G0 + M0 v' - x1~ - K2 x2~ + W^T S(Z), paper (24)."""
    if out is None:
        out = np.empty(x1_err.size)
    for i in range(x1_err.size):
        out[i] = coriolis_v[i] + gravity[i] + inertia_vdot[i] - x1_err[i] - k2[i] * x2_err[i] + network[i]
    return out


@njit(cache=True, inline="always")
def law(
    fns: MjFunctions,
    nom: NominalArrays,
    par: ControllerParams,
    st: ControllerState,
    q: np.ndarray,
    qd: np.ndarray,
    qd_d: np.ndarray,
    qdd_d: np.ndarray,
) -> None:
    """tau_c = tau_s + Ka theta (24), (27) of this tick into st.tau_cmd, from x1~ and x1~'
    already in `st`."""
    w = st.arhfpc_work
    signal = observer_signal(par.observer, par.observer_gain, q, st.x1_err_rate, w[W.signal])
    if st.started[OBSERVER_STARTED] == 0.0:
        for i in range(3):
            st.delta[i] = -signal[i]
        st.started[OBSERVER_STARTED] = 1.0
    disturbance_observer(st.delta, signal, st.d_hat)
    virtual_control(st.x1_err, qd_d, st.d_hat, par.k1, st.alpha)
    if st.started[FILTER_STARTED] == 0.0:
        st.v_state[:] = st.alpha
        st.started[FILTER_STARTED] = 1.0
    st.v[:] = st.v_state
    v_dot = filter_rate(st.v, st.alpha, par.t0, w[W.v_dot])
    for i in range(3):
        st.x2_err[i] = qd[i] - st.v[i]  # (19)
    for i in range(3):  # (23), scaled if normalised (D20)
        st.z[i] = q[i] * par.rbf_scale[i]
        st.z[3 + i] = qd[i] * par.rbf_scale[3 + i]
        st.z[6 + i] = st.v[i] * par.rbf_scale[6 + i]
        st.z[9 + i] = v_dot[i] * par.rbf_scale[9 + i]
    rbf_features(st.z, par.centres, par.rbf_width, st.features)
    matvec(st.weights, st.features, st.network)
    tau_s = position_law(
        nominal_coriolis(fns, nom, st.v, w[W.coriolis_v]),
        nom.G,
        matvec(nom.M, v_dot, w[W.inertia_v_dot]),
        st.x1_err,
        st.x2_err,
        par.k2,
        st.network,
        w[W.tau_s],
    )
    st.qd[:] = qd
    st.qdd_d[:] = qdd_d
    for i in range(3):
        st.tau_cmd[i] = tau_s[i] + par.ka[i] * st.theta[i]  # (27)


@njit(cache=True, inline="always")
def advance(
    fns: MjFunctions,
    nom: NominalArrays,
    par: ControllerParams,
    st: ControllerState,
    applied: np.ndarray,
) -> None:
    """Step the ADS (26), the weights (25), the observer (31) and the filter (18)."""
    w = st.arhfpc_work
    # The hybrid torque is outside tau_c, so the saturation excess of (26) is measured
    # against the whole commanded torque: dtau = sat(tau) - tau.
    delta_tau = w[W.delta_tau]
    for i in range(3):
        delta_tau[i] = applied[i] - (st.tau_cmd[i] + st.force_torque[i])
    st.theta[:] = auxiliary_saturation_system(st.theta, st.x2_err, delta_tau, par.k0, par.omega, par.period)
    adaptive_law(st.weights, st.features, st.x2_err, par.adaptation_gain, par.leakage, st.weight_rate)
    for i in range(st.weights.shape[0]):
        for j in range(st.weights.shape[1]):
            st.weights[i, j] += par.period * st.weight_rate[i, j]
    # Observer model term (D8): Gamma = -M0^-1 (C0 q' + G0) - x_d'', Psi tau with the
    # applied torque plus the measured wall reaction's joint torque J^T (0, 0, -into lambda).
    rate = w[W.rate]
    if par.observer == Observer.mdo:
        gamma = nominal_coriolis_qd(fns, nom, w[W.gamma])
        psi_tau = w[W.psi_tau]
        for i in range(3):
            gamma[i] += nom.G[i]
            psi_tau[i] = applied[i] - par.into * st.force[MEASURED] * nom.jac[2, i]
        solve3(nom.M, gamma, gamma)
        solve3(nom.M, psi_tau, psi_tau)
        for i in range(3):
            gamma[i] = -gamma[i] - st.qdd_d[i]
        mdo_rate(par.observer_gain, gamma, psi_tau, st.d_hat, rate)
    else:
        standard_rate(par.observer_gain, st.qd, st.d_hat, rate)
    for i in range(3):
        st.delta[i] += par.period * rate[i]
    low_pass_filter(st.v_state, st.alpha, par.decay, st.v_state)


@njit(cache=True, inline="always")
def write_internals(par: ControllerParams, st: ControllerState, out: np.ndarray) -> None:
    """INTERNALS into `out`, each group where INTERNALS puts it."""
    put(out, AT.x1_err, st.x1_err)
    put(out, AT.x2_err, st.x2_err)
    put(out, AT.v, st.v)
    put(out, AT.d_hat, st.d_hat)
    put(out, AT.theta, st.theta)
    for i in range(3):
        total = 0.0
        for w in st.weights[i]:
            total += w * w
        out[AT.w_norm + i] = np.sqrt(total)
    out[AT.kp] = st.force[KP]
    out[AT.ki] = st.force[KI]
    out[AT.force_cmd] = st.force[FORCE_CMD]
    for i in range(3):
        out[AT.tau_a + i] = par.ka[i] * st.theta[i]  # tau_a of (27), for the next tick
    put(out, AT.network, st.network)
    out[AT.basis_max] = st.features.max()
