"""The compiled controllers' data: parameters and states as named tuples of arrays.

numba compiles the tick functions (control/compiled.py) once for these types; every
built-in controller uses the same two tuples, with zeros where a kind has no such part.
"""

from __future__ import annotations

import functools
from collections import namedtuple
from importlib import import_module
from typing import TYPE_CHECKING, Any, NamedTuple, get_type_hints

import numpy as np

from puma_contact.interfaces import KIND_TABLE, AntiWindup, Hybrid
from puma_contact.robot.model import N_JOINTS
from puma_contact.settings import ControlSettings

# Rows of ControllerState.work: the tick's intermediate 3-vectors, one row each (no meaning
# between ticks). The ARHFPC position law, then its advance, then the baselines' laws.
WORK = (
    "signal",
    "v_dot",
    "coriolis_v",
    "inertia_v_dot",
    "tau_s",
    "delta_tau",
    "gamma",
    "psi_tau",
    "rate",
    "x2_minus_s",
    "coriolis",
)


def named_ints(names: tuple[str, ...], values: list[int] | range) -> Any:
    """A named tuple of ints, `.name` -> value: numba reads its fields as constants."""
    named: Any = namedtuple("Named", names)  # type: ignore[misc]  # its fields are known at run time
    return named(*values)


W = named_ints(WORK, range(len(WORK)))  # W.signal -> the row of `signal`

# Slots of ControllerState.flags (1.0 = true).
FIRST, FILTER_STARTED, OBSERVER_STARTED, HAS_PREV_ERROR = range(4)
# Slots of ControllerState.force.
INTEGRAL, ERROR, FORCE_CMD, KP, KI, PREV_ERROR, MEASURED = range(7)

# (label, size) of the internals every hybrid controller records, in order; a kind's own
# follow them, or (ARHFPC) replace them.
SHARED_INTERNALS: tuple[tuple[str, int], ...] = (
    ("x1_err", 3),
    ("x1_err_rate", 3),
    ("force_cmd", 1),
    ("force_integral", 1),
)


def internal_offsets(groups: tuple[tuple[str, int], ...]) -> Any:
    """Where each internal group starts in the internals row: `.x1_err` -> 0, and so on."""
    starts, start = [], 0
    for _, size in groups:
        starts.append(start)
        start += size
    return named_ints(tuple(name for name, _ in groups), starts)


class SharedParams(NamedTuple):
    """The fields of `ControllerParams` every kind has: the hybrid structure and the force
    loop (41)-(44); a kind's own follow, declared by its module's `Params`."""

    kind: int
    period: float  # control period T, s
    literal: bool  # hybrid mode: literal (paper) or projected (D1)
    cartesian: bool  # the task is defined in Cartesian space (plate_sweep)
    into: float  # the constrained direction into the wall: +1 up (wall above), -1 down (table)
    fuzzy: bool  # fuzzy-scheduled force gains (42)-(43) in (44), else fixed PI (41)
    anti_windup: int  # a interfaces.AntiWindup (D21)
    integral_limit: float  # N s, for CLAMP
    kp0: float
    ki0: float
    error_scale: float  # fuzzy sets of the force error, N
    rate_scale: float  # and of its rate, N/s
    dkp_step: float
    dki_step: float


if TYPE_CHECKING:

    class ControllerParams(SharedParams):
        """The record as the type checker sees it: it is built from the table at run time
        (`__getattr__`), so a kind's own fields are typed Any."""

        def __getattr__(self, name: str) -> Any: ...


def __getattr__(name: str) -> Any:
    """`ControllerParams`, every parameter of a compiled controller in one named tuple (numba
    compiles the tick once for it): the shared fields, then each kind's own, in table order,
    zeros where a kind has no such field. It is built at its first use because the kinds'
    modules, which declare their fields, import this one."""
    if name == "ControllerParams":
        return _params_type()[0]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@functools.cache
def _params_type() -> tuple[Any, dict[str, Any]]:
    """The record's type and its fields' types."""
    fields = get_type_hints(SharedParams)
    for row in KIND_TABLE:
        own = get_type_hints(import_module(row.module).Params)
        if taken := sorted(set(own) & set(fields)):  # one record for all kinds: each field once
            raise TypeError(f"{row.module}.Params: the fields {', '.join(taken)} are another kind's or shared")
        fields |= own
    return namedtuple("ControllerParams", list(fields), module=__name__), fields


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
    work: np.ndarray  # (len(WORK), 3) the tick's intermediate vectors (no meaning between ticks)


def new_state(nodes: int) -> ControllerState:
    """Zeroed state for a controller with `nodes` RBF nodes (0 for the baselines)."""
    fields = {name: np.zeros(N_JOINTS) for name in ControllerState._fields}
    fields["flags"] = np.zeros(4)
    fields["force"] = np.zeros(7)
    fields["weights"] = np.zeros((N_JOINTS, nodes))
    fields["features"] = np.zeros(nodes)
    fields["z"] = np.zeros(4 * N_JOINTS)
    fields["weight_rate"] = np.zeros((N_JOINTS, nodes))
    fields["work"] = np.zeros((len(WORK), N_JOINTS))
    return ControllerState(**fields)


def reset_state(st: ControllerState, par: ControllerParams) -> None:
    """Back to t = 0: zeros, first tick pending, force gains at Kp0, Ki0."""
    for array in st:
        array[...] = 0.0
    st.flags[FIRST] = 1.0
    st.force[KP], st.force[KI] = par.kp0, par.ki0


def rbf_input_scale(p: Any) -> np.ndarray:  # p: the [arhfpc] section, settings.SECTIONS["arhfpc"]
    """Per input of Z = [q, q', v, v'] (3 each): 1 for raw inputs; for normalised ones, the
    stated range maps to the outermost centre, max |rbf_range| (D20)."""
    if p.rbf_inputs == "raw":
        return np.ones(4 * N_JOINTS)
    top = max(abs(v) for v in p.rbf_range)
    return np.repeat(top / np.array(p.rbf_input_range, dtype=float), N_JOINTS)


def controller_params(config: ControlSettings, kind: int, own: dict[str, Any]) -> ControllerParams:
    """The compiled controller's parameters from its section of the settings (validated
    there): the shared part (period, hybrid mode, the fixed-gain PI force loop (41)), then
    the kind's `own` fields (from its module's params builder, which may also set shared
    ones); zeros elsewhere."""
    f = config.force_pi
    shared = dict(
        kind=kind,
        period=config.control_period,
        literal=Hybrid[config.hybrid] is Hybrid.literal,
        cartesian=config.cartesian,
        into=config.into,
        anti_windup=int(AntiWindup[f.anti_windup]),
        integral_limit=f.integral_limit,
        kp0=f.kp0,
        ki0=f.ki0,
    )
    record, fields = _params_type()
    zeros = {name: _ZEROS.get(type_, np.zeros(0)) for name, type_ in fields.items()}
    return record(**(zeros | shared | own))


_ZEROS: dict[Any, Any] = {bool: False, int: 0, float: 0.0}  # by the field's type; an array gets np.zeros(0)
