"""What crosses the layers: the measurement a controller sees, the fault that ends a run, the
stop request of a signal, the contract of a sink (a recorder or viewer of blocks of record
rows) with the status it is closed with, the table of the built-in controller kinds
(`KIND_TABLE`), and the settings' named choices that the compiled code reads as numbers.

They live below the plant, the controllers and the recorders, so that a controller needs no
import of the plant to read its sensors, and a recorder or viewer none of the loop to stop.
Each choice's names and codes are declared once: `settings.CHOICES` takes the names
(`names`), the compiled code compares the codes (numba reads an `IntEnum` member as an
integer constant). A controller kind is its row of `KIND_TABLE` and the module it names:
`ControllerKind` is made from the table, settings.py makes the kinds' sections, defaults,
signs and search ranges from their gains, and control/ the rest from their modules.
"""

from __future__ import annotations

import signal
from enum import IntEnum
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

if TYPE_CHECKING:  # the command line's start imports this module: no numpy for annotations
    import numpy as np

EXIT_CODES = {"SIGINT": 130, "SIGTERM": 143}  # a command stopped by a signal: 128 + its number


class Measurement(NamedTuple):
    """What a controller may know: time, encoder angles (slip included), joint rates, force.

    A named tuple: made once per tick, it must be cheap to build."""

    t: float
    q: np.ndarray
    qd: np.ndarray
    force: float


class RunStatus(NamedTuple):
    """How a run ended, as its sinks are closed with it (and the MCAP file's /run/status)."""

    status: str  # completed | fault | interrupted | error | truncated (a replayed recording cut short)
    reason: str  # "" for completed
    sim_time: float  # s simulated
    ticks: int
    detail: str = ""  # the traceback of a Python controller that raised, if one did


class Sink(Protocol):
    """A recorder or viewer of a run: takes every block of record rows, in order (the last
    may be short or empty; it must not change them), then is closed once with the run's
    status. `close` returns a note for the user (a viewer that could not be reached, a
    recording cut short), or None."""

    def __call__(self, block: np.ndarray, /) -> None: ...

    def close(self, status: RunStatus) -> str | None: ...


class RunFault(RuntimeError):
    """The simulation reached a state from which the run cannot go on."""


class StopRequest:
    """Set from a signal handler; the loop stops at the next chunk of ticks (and a served
    viewer stream closes)."""

    signal_name: str | None = None

    @classmethod
    def request(cls, name: str) -> None:
        cls.signal_name = name


def install_stop_handlers() -> None:
    """SIGINT and SIGTERM ask the running loop to stop at its next chunk (and close its files)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _frame: StopRequest.request(signal.Signals(signum).name))


VECTOR = tuple[float, ...]  # a per-joint (or per-input) list of numbers
TUNE_RANGE = (0.1, 10.0)  # `tune`'s factors of a gain's value: two decades around the paper's value


class Gain(NamedTuple):
    """One setting of a kind's table `[NAME]`, with what settings.py derives from it."""

    key: str
    default: float | VECTOR | None = None  # None: every preset sets it (experiments/presets/NAME.toml)
    note: str = ""  # units, the paper's equation
    sign: str = "> 0"  # what a value must be: "> 0", ">= 0" or "" (any)
    tune: bool = False  # `tune` varies it, by TUNE_RANGE unless experiments/search_space.toml says otherwise
    type: Any = None  # of a gain without a default: float, int, str or VECTOR (else its default's)

    @property
    def hint(self) -> Any:
        """The type of its field in the kind's typed section (settings.SECTIONS)."""
        if self.default is None:
            return self.type
        return VECTOR if isinstance(self.default, tuple) else type(self.default)


def _per_joint(value: float) -> VECTOR:
    return (value, value, value)


class KindSpec(NamedTuple):
    """One built-in (compiled) controller kind, declared once: `KIND_TABLE` has a row each.

    `module` is its law's module, a dotted path that only control/ imports (it is compiled
    code; this table is read by the settings and the command line, which load no numba).
    From `gains` settings.py derives the kind's typed section, its defaults, the signs its
    values must have and the gains `tune` varies."""

    name: str  # the value of the `controller` setting, and the name of its table of gains
    module: str
    note: str  # what its table holds
    gains: tuple[Gain, ...]
    # Its law reads no nominal dynamics (M0, C0, G0): the model error (7) of scenario 3 cannot reach it.
    model_free: bool = False
    tune_also: tuple[str, ...] = ()  # other tables' gains `tune` varies for it


FIXED_PI = ("force_pi.kp0", "force_pi.ki0")  # the baselines' fixed-gain PI force loop (41)

KIND_TABLE: tuple[KindSpec, ...] = (
    KindSpec(
        "arhfpc",
        "puma_contact.control.arhfpc",
        "the paper's Table 1 (presets/NAME.toml)",
        (
            Gain("k0", sign=">= 0", tune=True, type=VECTOR, note="ADS decay K0 (26)"),
            Gain("k1", tune=True, type=VECTOR, note="virtual control gain K1 (16)"),
            Gain("k2", tune=True, type=VECTOR, note="velocity error gain K2 (24)"),
            Gain("ka", sign=">= 0", tune=True, type=VECTOR, note="ADS output gain Ka (27)"),
            Gain("t0", type=float, note="s: filter time constant T0 (18)"),
            Gain("omega", type=float, note="ADS threshold (26)"),
            Gain("observer", sign="", type=str, note="mdo | standard"),
            Gain("observer_gain", tune=True, type=VECTOR, note="L (31)"),
            Gain("rbf_nodes", type=int, note="l"),
            Gain("rbf_width", type=float, note="eta (11)"),
            Gain("rbf_range", sign="", type=VECTOR, note="low, high of the centres' diagonal"),
            Gain("rbf_inputs", sign="", type=str, note="raw | normalised (D20)"),
            Gain("rbf_input_range", type=VECTOR),
            Gain("adaptation_gain", sign=">= 0", tune=True, type=float, note="P (25)"),
            Gain("leakage", sign=">= 0", type=float, note="sigma (25)"),
            Gain("kp0", sign=">= 0", tune=True, type=float, note="Kp0 (43)"),
            Gain("ki0", sign=">= 0", tune=True, type=float, note="Ki0 (43)"),
            Gain("fuzzy_error_scale", type=float, note="N"),
            Gain("fuzzy_rate_scale", type=float, note="N/s"),
            Gain("dkp_step", sign=">= 0", tune=True, type=float, note="the fuzzy dKp step (D6)"),
            Gain("dki_step", sign=">= 0", tune=True, type=float, note="the fuzzy dKi step (D6)"),
        ),
    ),
    KindSpec(
        "pd",
        "puma_contact.control.pd",
        "(61)",
        (Gain("kp", 200.0, tune=True), Gain("kd", 150.0, tune=True)),
        model_free=True,  # (61): -kp x1~ - kd x1~', no gravity compensation
        tune_also=FIXED_PI,
    ),
    KindSpec(
        "smc",
        "puma_contact.control.smc",
        "(62), read with ks1 in the inertial term (D5)",
        (Gain("ks1", _per_joint(10.0), tune=True), Gain("ks2", _per_joint(15.0), tune=True)),
        tune_also=FIXED_PI,
    ),
    KindSpec(
        "backstepping",
        "puma_contact.control.backstepping",
        "(63)",
        (Gain("kb1", _per_joint(50.0), tune=True), Gain("kb2", _per_joint(45.0), tune=True)),
        tune_also=FIXED_PI,
    ),
)

# The built-in controllers, ids in table order. Built from the table, so mypy sees an IntEnum
# without members (it types only literal member lists).
ControllerKind = IntEnum("ControllerKind", [(k.name, i) for i, k in enumerate(KIND_TABLE)])  # type: ignore[misc]


class Observer(IntEnum):
    """`arhfpc.observer`: (31) as printed, or the standard nonlinear observer (D2)."""

    mdo = 0
    standard = 1


class Hybrid(IntEnum):
    """`hybrid`: the position loop sees no error along the wall's normal, or the whole (D1)."""

    projected = 0
    literal = 1


class AntiWindup(IntEnum):
    """`force_pi.anti_windup`: of the force integral (D21)."""

    none = 0
    clamp = 1
    conditional = 2


class Nominal(IntEnum):
    """`nominal`: how the nominal model computes M0, C0, G0, the TCP and J: MuJoCo's passes, or
    the closed form of robot/closed_form.py (equal to rounding, in fewer operations)."""

    rne = 0
    closed_form = 1


class Saturation(IntEnum):
    """`saturation`: each joint clipped to its limit, or the torque vector scaled (D23)."""

    per_joint = 0
    scaled = 1


def names(choice: type[IntEnum]) -> tuple[str, ...]:
    """The names a setting of this choice allows, in code order."""
    return tuple(member.name for member in choice)
