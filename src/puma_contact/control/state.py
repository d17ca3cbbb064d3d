"""The compiled controllers' data: parameters and states as named tuples of arrays.

numba compiles the tick functions (control/compiled.py) once for these types; every
built-in controller uses the same two tuples, with zeros where a kind has no such part.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from puma_contact.control.parts.filters import filter_decay
from puma_contact.control.parts.force import ANTI_WINDUP
from puma_contact.control.parts.hybrid import HYBRID_MODES
from puma_contact.control.parts.observers import OBSERVERS
from puma_contact.control.parts.rbf import diagonal_centres
from puma_contact.robot.model import N_JOINTS
from puma_contact.settings import ControlSettings

# Controller kinds of the compiled path.
ARHFPC_KIND, PD_KIND, SMC_KIND, BACKSTEPPING_KIND = 0, 1, 2, 3

WORK_ROWS = 6  # rows of ControllerState.work

# Slots of ControllerState.flags (1.0 = true).
FIRST, FILTER_STARTED, OBSERVER_STARTED, HAS_PREV_ERROR = range(4)
# Slots of ControllerState.force.
INTEGRAL, ERROR, FORCE_CMD, KP, KI, PREV_ERROR, MEASURED = range(7)


class ControllerParams(NamedTuple):
    """Every parameter of a compiled controller (unused ones are zeros for simpler kinds)."""

    kind: int
    period: float  # control period T, s
    literal: bool  # hybrid mode: literal (paper) or projected (D1)
    cartesian: bool  # the task is defined in Cartesian space (plate_sweep)
    into: float  # the constrained direction into the wall: +1 up (wall above), -1 down (table)
    fuzzy: bool  # fuzzy-scheduled force gains (42)-(43) in (44), else fixed PI (41)
    anti_windup: int  # force.NO_ANTI_WINDUP, CLAMP or CONDITIONAL (D21)
    integral_limit: float  # N s, for CLAMP
    kp0: float
    ki0: float
    error_scale: float  # fuzzy sets of the force error, N
    rate_scale: float  # and of its rate, N/s
    dkp_step: float
    dki_step: float
    pd_kp: float  # (61)
    pd_kd: float
    ks1: np.ndarray  # (62)
    ks2: np.ndarray
    kb1: np.ndarray  # (63)
    kb2: np.ndarray
    k0: np.ndarray  # ARHFPC, Table 1
    k1: np.ndarray
    k2: np.ndarray
    ka: np.ndarray
    t0: float
    decay: float  # exp(-T / T0) of the command filter (18)
    omega: float
    observer: int  # observers.MDO or observers.STANDARD
    observer_gain: np.ndarray
    centres: np.ndarray  # (l,) RBF centres on the diagonal
    rbf_scale: np.ndarray  # (12,) multiplies Z = [q, q', v, v'] before the basis (1 when raw, D20)
    rbf_width: float
    adaptation_gain: float
    leakage: float


class ControllerState(NamedTuple):
    """Every state of a compiled controller; all arrays, changed in place, reset to zeros."""

    q_prev: np.ndarray  # q of the previous tick (for x1~')
    x1_err: np.ndarray  # (14), projected
    x1_err_rate: np.ndarray  # x1~' from the measured position's rate
    force_torque: np.ndarray  # tau_lambda = J^T S2 F (45)
    tau_cmd: np.ndarray  # the position law's torque (tau_c of (27) for ARHFPC)
    flags: np.ndarray  # FIRST, FILTER_STARTED, OBSERVER_STARTED, HAS_PREV_ERROR
    force: np.ndarray  # INTEGRAL, ERROR, FORCE_CMD, KP, KI, PREV_ERROR, MEASURED
    s: np.ndarray  # SMC sliding surface (62)
    alpha: np.ndarray  # ARHFPC virtual control (16)
    v: np.ndarray  # filter output of this tick (18)
    v_state: np.ndarray  # filter state, advanced
    x2_err: np.ndarray  # (19)
    theta: np.ndarray  # ADS (26)
    delta: np.ndarray  # observer state (31)
    d_hat: np.ndarray  # observer estimate (31)
    qd: np.ndarray  # q' of this tick
    qdd_d: np.ndarray  # x_d'' of this tick
    weights: np.ndarray  # (3, l) RBF weights (25)
    features: np.ndarray  # (l,) S(Z) of this tick
    network: np.ndarray  # W^T S(Z) of this tick
    z: np.ndarray  # (12,) the network's input Z of this tick
    weight_rate: np.ndarray  # (3, l) W' of (25)
    work: np.ndarray  # (WORK_ROWS, 3) the tick's intermediate vectors (no meaning between ticks)


def new_state(nodes: int) -> ControllerState:
    """Zeroed state for a controller with `nodes` RBF nodes (0 for the baselines)."""
    fields = {name: np.zeros(N_JOINTS) for name in ControllerState._fields}
    fields["flags"] = np.zeros(4)
    fields["force"] = np.zeros(7)
    fields["weights"] = np.zeros((N_JOINTS, nodes))
    fields["features"] = np.zeros(nodes)
    fields["z"] = np.zeros(4 * N_JOINTS)
    fields["weight_rate"] = np.zeros((N_JOINTS, nodes))
    fields["work"] = np.zeros((WORK_ROWS, N_JOINTS))
    return ControllerState(**fields)


def reset_state(st: ControllerState, par: ControllerParams) -> None:
    """Back to t = 0: zeros, first tick pending, force gains at Kp0, Ki0."""
    for array in st:
        array[...] = 0.0
    st.flags[FIRST] = 1.0
    st.force[KP], st.force[KI] = par.kp0, par.ki0


def rbf_input_scale(p: dict) -> np.ndarray:
    """Per input of Z = [q, q', v, v'] (3 each): 1 for raw inputs; for normalised ones, the
    stated range maps to the outermost centre, max |rbf_range| (D20)."""
    if p["rbf_inputs"] == "raw":
        return np.ones(4 * N_JOINTS)
    top = max(abs(v) for v in p["rbf_range"])
    return np.repeat(top / np.array(p["rbf_input_range"], dtype=float), N_JOINTS)


def controller_params(config: ControlSettings, kind: int) -> ControllerParams:
    """The compiled controller's parameters from its section of the settings (validated there)."""
    period = config.control_period
    fuzzy = kind == ARHFPC_KIND
    force = config.arhfpc if fuzzy else config.force_pi
    p = config.arhfpc
    nodes = p["rbf_nodes"] if fuzzy else 0
    three = np.zeros(N_JOINTS)

    def arr(x: object) -> np.ndarray:
        return np.array(x, dtype=float)

    return ControllerParams(
        kind=kind,
        period=period,
        literal=HYBRID_MODES[config.hybrid],
        cartesian=config.cartesian,
        into=config.into,
        fuzzy=fuzzy,
        anti_windup=ANTI_WINDUP[config.force_pi["anti_windup"]],
        integral_limit=float(config.force_pi["integral_limit"]),
        kp0=float(force["kp0"]),
        ki0=float(force["ki0"]),
        error_scale=float(p["fuzzy_error_scale"]),
        rate_scale=float(p["fuzzy_rate_scale"]),
        dkp_step=float(p["dkp_step"]),
        dki_step=float(p["dki_step"]),
        pd_kp=float(config.pd["kp"]),
        pd_kd=float(config.pd["kd"]),
        ks1=arr(config.smc["ks1"]),
        ks2=arr(config.smc["ks2"]),
        kb1=arr(config.backstepping["kb1"]),
        kb2=arr(config.backstepping["kb2"]),
        k0=arr(p["k0"]) if fuzzy else three,
        k1=arr(p["k1"]),
        k2=arr(p["k2"]),
        ka=arr(p["ka"]),
        t0=float(p["t0"]),
        decay=filter_decay(p["t0"], period),
        omega=float(p["omega"]),
        observer=OBSERVERS[p["observer"]],
        observer_gain=arr(p["observer_gain"]),
        centres=diagonal_centres(nodes, *p["rbf_range"]),
        rbf_scale=rbf_input_scale(p),
        rbf_width=float(p["rbf_width"]),
        adaptation_gain=float(p["adaptation_gain"]),
        leakage=float(p["leakage"]),
    )
