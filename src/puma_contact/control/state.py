"""The compiled controllers' data: parameters and states as named tuples of arrays.

numba compiles the tick functions (control/compiled.py) once for these types; every
built-in controller uses the same two tuples, the shared fields followed by each kind's own
(its module's `Params` and `State`), with empty arrays or zeros where a kind has no such part.
"""

from __future__ import annotations

import functools
from collections import namedtuple
from importlib import import_module
from typing import TYPE_CHECKING, Annotated, Any, NamedTuple, get_args, get_type_hints

import numpy as np

from puma_contact.interfaces import KIND_TABLE, AntiWindup, Hybrid
from puma_contact.robot.model import N_JOINTS
from puma_contact.settings import ControlSettings


def named_ints(names: tuple[str, ...], values: list[int] | range) -> Any:
    """A named tuple of ints, `.name` -> value: numba reads its fields as constants."""
    named: Any = namedtuple("Named", names)  # type: ignore[misc]  # its fields are known at run time
    return named(*values)


def slots(names: tuple[str, ...]) -> Any:
    """Slots of a state vector by name, `.name` -> its index: a kind's scratch rows, say."""
    return named_ints(names, range(len(names)))


# Slots of ControllerState.flags (1.0 = true).
FIRST, HAS_PREV_ERROR = range(2)
# Slots of ControllerState.force.
INTEGRAL, ERROR, FORCE_CMD, KP, KI, PREV_ERROR, MEASURED = range(7)

# A state field's type: an array of the shape its annotation's metadata gives, one entry per
# axis, an int or the name of a `ControllerParams` field whose length it is.
Joints = Annotated[np.ndarray, N_JOINTS]  # one entry per actuated joint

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


class SharedState(NamedTuple):
    """The fields of `ControllerState` every kind has: the hybrid structure and the force
    loop; a kind's own follow, declared by its module's `State`. Arrays, changed in place."""

    q_prev: Joints  # q of the previous tick (for x1~')
    x1_err: Joints  # (14), projected
    x1_err_rate: Joints  # x1~' from the measured position's rate
    force_torque: Joints  # tau_lambda = J^T S2 F (45)
    tau_cmd: Joints  # the position law's torque (tau_c of (27) for ARHFPC)
    flags: Annotated[np.ndarray, 2]  # FIRST, HAS_PREV_ERROR
    force: Annotated[np.ndarray, 7]  # INTEGRAL, ERROR, FORCE_CMD, KP, KI, PREV_ERROR, MEASURED


if TYPE_CHECKING:

    class ControllerParams(SharedParams):
        """The record as the type checker sees it: it is built from the table at run time
        (`__getattr__`), so a kind's own fields are typed Any."""

        def __getattr__(self, name: str) -> Any: ...

    class ControllerState(SharedState):
        """As `ControllerParams`: built from the table at run time."""

        def __getattr__(self, name: str) -> Any: ...


def __getattr__(name: str) -> Any:
    """`ControllerParams` and `ControllerState`, every parameter and every state of a compiled
    controller in one named tuple each (numba compiles the tick once for them): the shared
    fields, then each kind's own, in table order. They are built at their first use because
    the kinds' modules, which declare their fields, import this one."""
    if name in _RECORDS:
        return _record(name)[0]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# record -> (its shared fields, the kinds' own class, whether a kind may lack one): every kind
# has parameters, only a kind with states of its own declares a `State`.
_RECORDS = {"ControllerParams": (SharedParams, "Params", False), "ControllerState": (SharedState, "State", True)}


@functools.cache
def _record(name: str) -> tuple[Any, dict[str, Any]]:
    """The record's type and its fields' types (a state's with their shapes)."""
    shared, own_name, optional = _RECORDS[name]
    fields = get_type_hints(shared, include_extras=True)
    for row in KIND_TABLE:
        module = import_module(row.module)
        declared = getattr(module, own_name, None) if optional else getattr(module, own_name)
        own = {} if declared is None else get_type_hints(declared, include_extras=True)
        if taken := sorted(set(own) & set(fields)):  # one record for all kinds: each field once
            raise TypeError(f"{row.module}.{own_name}: the fields {', '.join(taken)} are another kind's or shared")
        fields |= own
    return namedtuple(name, list(fields), module=__name__), fields


def new_state(par: ControllerParams) -> ControllerState:
    """Zeroed state for the controller of `par`, each array of the shape its field declares
    (an ARHFPC state sized by the RBF centres is empty for the baselines, which have none)."""
    record, fields = _record("ControllerState")
    return record(**{name: np.zeros(_shape(type_, par)) for name, type_ in fields.items()})


def _shape(type_: Any, par: ControllerParams) -> tuple[int, ...]:
    """A state field's shape from its annotation: `Annotated[np.ndarray, 3, "centres"]` is
    (3, len(par.centres))."""
    return tuple(n if isinstance(n, int) else len(getattr(par, n)) for n in get_args(type_)[1:])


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
    record, fields = _record("ControllerParams")
    zeros = {name: _ZEROS.get(type_, np.zeros(0)) for name, type_ in fields.items()}
    return record(**(zeros | shared | own))


_ZEROS: dict[Any, Any] = {bool: False, int: 0, float: 0.0}  # by the field's type; an array gets np.zeros(0)
