"""What every hybrid controller shares: nominal model, hybrid errors, force loop, tick period.

A controller is driven in two phases per tick: `compute(meas, ref)` returns the commanded
torque; `advance(applied)` is then told the saturated torque and steps the internal states
(forward Euler over one control period unless a part says otherwise).

Two kinds of controller share this interface:
- `HybridController`: written in Python (the base for your own controllers: implement
  `position_law`); the loop calls it from a Python control callback.
- `CompiledController`: the built-in ones. Their state and parameters are plain arrays in
  named tuples (`ControllerState`, `ControllerParams`) and every tick runs in numba-compiled
  functions (control/compiled.py), which the compiled loop calls without Python.
  `compute` and `advance` call the very same functions, so tests drive the same code.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from puma_contact.control.compiled import controller_advance, controller_compute, controller_internals
from puma_contact.control.parts.force import integrate_error, pi_force
from puma_contact.control.parts.hybrid import force_torque, position_error
from puma_contact.control.state import SHARED_INTERNALS, controller_params, new_state, reset_state
from puma_contact.interfaces import AntiWindup, Hybrid, Measurement
from puma_contact.robot.model import N_JOINTS
from puma_contact.robot.nominal import NominalModel
from puma_contact.settings import ControlSettings, Settings, control_settings
from puma_contact.tasks.tasks import Reference


def nominal_model(config: ControlSettings) -> NominalModel:
    """The controller's own model of the robot, with scenario 3's uncertainty (7)."""
    return NominalModel(config.dM, config.dC, config.dG, motor_inertia=config.motor_inertia, method=config.nominal)


class HybridController:
    """A controller written in Python: subclasses implement `position_law` and may add
    states (reset them in `_reset_states`) and internals (`internal_groups`, `internals`).

    The shared part, per tick: the nominal model at the measured state, the hybrid position
    error (14), x1~' from the measured position's rate, the fixed-gain PI force loop (41)
    and the hybrid sum (46).
    """

    name = "base"
    # (label, size) of the values `internals()` returns, in order.
    internal_groups: tuple[tuple[str, int], ...] = SHARED_INTERNALS

    @property
    def internals_size(self) -> int:
        return sum(size for _, size in self.internal_groups)

    def __init__(self, settings: Settings) -> None:
        # A controller of your own gets the whole resolved settings (it may read any table,
        # its own included); the shared part reads only its section.
        config = control_settings(settings)
        self.nominal = nominal_model(config)
        self.period = config.control_period
        self.literal = Hybrid[config.hybrid] is Hybrid.literal
        self.cartesian = config.cartesian
        self.into = config.into
        f = config.force_pi
        self.kp0, self.ki0 = f.kp0, f.ki0
        self.anti_windup, self.integral_limit = int(AntiWindup[f.anti_windup]), f.integral_limit
        self.reset()

    def reset(self) -> None:
        """Back to the state before the first tick."""
        self._first = True
        self.force_integral = 0.0
        self._force_error = 0.0
        self._force = 0.0
        self._commanded = np.zeros(N_JOINTS)
        self._q_prev = np.zeros(N_JOINTS)
        self.q = np.zeros(N_JOINTS)
        self.x1_err = np.zeros(N_JOINTS)
        self.x1_err_rate = np.zeros(N_JOINTS)
        self.force_cmd = 0.0
        self.force_torque = np.zeros(N_JOINTS)
        self._reset_states()

    def _reset_states(self) -> None:
        """Subclasses reset their own states here."""

    def compute(self, meas: Measurement, ref: Reference) -> np.ndarray:
        """The commanded torque of this tick (before saturation)."""
        nom = self.nominal
        nom.update(meas.q, meas.qd)
        self.q = meas.q
        self.x1_err = position_error(self.literal, self.cartesian, meas.q, ref.q, nom.tcp, ref.tcp, nom.jac)
        # x1~' from the measured position's rate (slip included); on the first tick, from q'.
        rate = meas.qd if self._first else (meas.q - self._q_prev) / self.period
        self.x1_err_rate = rate - ref.qd
        self._force_error = meas.force - ref.force
        self._force = meas.force
        self.force_cmd = pi_force(self._force_error, self.force_integral, self.kp0, self.ki0)
        self.force_torque = force_torque(nom.jac, self.force_cmd, self.into)
        self._commanded = self.position_law(meas, ref) + self.force_torque  # (46)
        return self._commanded

    def position_law(self, meas: Measurement, ref: Reference) -> np.ndarray:
        raise NotImplementedError

    def advance(self, applied: np.ndarray) -> None:
        """Step the states over one control period, told the saturated torque."""
        self._q_prev = self.q
        self._first = False
        hold = bool(np.any(applied != self._commanded)) or self._force <= 0.0
        self.force_integral = integrate_error(
            self.force_integral, self._force_error, self.period, self.anti_windup, self.integral_limit, hold
        )

    def internals(self) -> np.ndarray:
        """This tick's internal values, in the order of `internal_groups`."""
        return np.concatenate([self.x1_err, self.x1_err_rate, [self.force_cmd, self.force_integral]])


class CompiledController(HybridController):
    """A built-in controller whose tick runs in compiled code (control/compiled.py). Each
    kind is a subclass made from its row of control/kinds.py, which sets these two."""

    kind = -1  # a interfaces.ControllerKind
    own_params: Callable[[ControlSettings], dict[str, Any]]  # the kind's params builder

    def __init__(self, config: ControlSettings) -> None:
        self.nominal = nominal_model(config)
        self.period = config.control_period
        self.params = controller_params(config, self.kind, type(self).own_params(config))
        self.state = new_state(self.params)
        self.reset()

    def reset(self) -> None:
        reset_state(self.state, self.params)

    def compute(self, meas: Measurement, ref: Reference) -> np.ndarray:
        nom = self.nominal
        return controller_compute(
            nom.fns,
            nom.arrays,
            self.params,
            self.state,
            meas.q,
            meas.qd,
            meas.force,
            ref.q,
            ref.qd,
            ref.qdd,
            ref.tcp,
            ref.force,
            np.empty(N_JOINTS),
        )

    def advance(self, applied: np.ndarray) -> None:
        controller_advance(self.nominal.fns, self.nominal.arrays, self.params, self.state, applied)

    def internals(self) -> np.ndarray:
        out = np.empty(self.internals_size)
        controller_internals(self.params, self.state, out)
        return out
