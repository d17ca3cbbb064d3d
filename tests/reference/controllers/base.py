"""What every hybrid controller shares: nominal model, hybrid errors, force loop, tick period.

A controller is driven in two phases per tick: `compute(meas, ref)` returns the commanded
torque; `advance(applied)` is then told the saturated torque and steps the internal states
(forward Euler over one control period).
"""

from __future__ import annotations

import numpy as np

from puma_contact.settings import Settings
from puma_contact.tasks.tasks import Reference
from reference.force import PIForceLoop
from reference.hybrid import force_torque, position_error
from reference.model import N_JOINTS, NominalModel
from reference.plant import Measurement


class HybridController:
    """Base class: subclasses implement `position_law` and may add states and internals."""

    name = "base"
    # (label, size) of the values `internals()` returns, in order.
    internal_groups: tuple[tuple[str, int], ...] = (
        ("x1_err", 3),
        ("x1_err_rate", 3),
        ("force_cmd", 1),
        ("force_integral", 1),
    )

    @property
    def internals_size(self) -> int:
        return sum(size for _, size in self.internal_groups)

    def __init__(self, settings: Settings) -> None:
        u = settings["uncertainty"]
        self.nominal = NominalModel(u["dM"], u["dC"], u["dG"])
        self.period = settings["control_period"]
        self.hybrid = settings["hybrid"]
        self.cartesian = settings["task"] == "plate_sweep"
        self.force_loop = self._make_force_loop(settings)
        self._q_prev = np.zeros(N_JOINTS)
        self._first = True
        self.x1_err = np.zeros(N_JOINTS)
        self.x1_err_rate = np.zeros(N_JOINTS)
        self.force_cmd = 0.0
        self.force_torque = np.zeros(N_JOINTS)
        self.q = np.zeros(N_JOINTS)

    def _make_force_loop(self, settings: Settings) -> PIForceLoop:
        f = settings["force_pi"]
        return PIForceLoop(f["kp0"], f["ki0"], self.period)

    def reset(self) -> None:
        self._first = True
        self.force_loop.reset()
        self._reset_states()

    def _reset_states(self) -> None:
        """Subclasses reset their own states here."""

    def compute(self, meas: Measurement, ref: Reference) -> np.ndarray:
        nom = self.nominal
        nom.update(meas.q, meas.qd)
        self.q = meas.q
        self.x1_err = position_error(self.hybrid, self.cartesian, meas.q, ref.q, nom.tcp, ref.tcp, nom.jac)
        # x1~' from the measured position's rate (slip included); on the first tick, from q'.
        rate = meas.qd if self._first else (meas.q - self._q_prev) / self.period
        self.x1_err_rate = rate - ref.qd
        self.force_cmd = self.force_loop.command(meas.force, ref.force)
        self.force_torque = force_torque(nom.jac, self.force_cmd)
        return self.position_law(meas, ref) + self.force_torque  # (46)

    def position_law(self, meas: Measurement, ref: Reference) -> np.ndarray:
        raise NotImplementedError

    def advance(self, applied: np.ndarray) -> None:
        self._q_prev = self.q
        self._first = False
        self.force_loop.advance()

    def internals(self) -> np.ndarray:
        return np.concatenate([self.x1_err, self.x1_err_rate, [self.force_cmd, self.force_loop.integral]])
