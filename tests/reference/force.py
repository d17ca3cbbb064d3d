"""The force loop along the constrained direction: PI with fixed gains (41).

Sign (deviation D4): the commanded force into the wall is F_z = -(Kp e + Ki int e dt) with
e = lambda - lambda_d, so the robot pushes harder when it presses too little.
"""

from __future__ import annotations

import numpy as np


def pi_force(error: float, integral: float, kp: float, ki: float) -> float:
    """F_z = -(Kp e + Ki int e dt), paper (41)/(44) with the sign of D4."""
    return -(kp * error + ki * integral)


class PIForceLoop:
    """Fixed-gain PI force loop of the baselines; state: the error integral."""

    def __init__(self, kp0: float, ki0: float, period: float) -> None:
        self.kp, self.ki, self.period = kp0, ki0, period
        self.integral = 0.0
        self._error = 0.0

    def reset(self) -> None:
        self.integral = 0.0
        self._error = 0.0

    def command(self, force: float, force_d: float) -> float:
        self._error = force - force_d
        return pi_force(self._error, self.integral, self.kp, self.ki)

    def advance(self) -> None:
        """Forward-Euler step of the integral with this tick's error."""
        self.integral += self._error * self.period


# Rule tables (deviation D6: Tables 2-3 are missing from our copy of the paper).
# Rows: error N, Z, P; columns: error rate N, Z, P; entries in units of the output's P value.
DKP_RULES = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
DKI_RULES = np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 1.0], [0.0, -1.0, -1.0]])


def memberships(x: float, scale: float) -> np.ndarray:
    """Triangular fuzzy sets N, Z, P on x / scale, saturated at +-1 (they sum to 1)."""
    u = min(max(x / scale, -1.0), 1.0)
    return np.array([max(-u, 0.0), 1.0 - abs(u), max(u, 0.0)])


def fuzzy_gains(
    error: float,
    error_rate: float,
    error_scale: float,
    rate_scale: float,
    dkp_step: float,
    dki_step: float,
) -> tuple[float, float]:
    """(dKp, dKi) of (42): singleton fuzzification, product inference, centre average."""
    weights = np.outer(memberships(error, error_scale), memberships(error_rate, rate_scale))
    total = weights.sum()
    return (
        dkp_step * float(np.sum(weights * DKP_RULES)) / total,
        dki_step * float(np.sum(weights * DKI_RULES)) / total,
    )


class FuzzyPIForceLoop(PIForceLoop):
    """PI force loop with fuzzy-scheduled gains (42)-(44): K = K0 + dK(e, e')."""

    def __init__(
        self,
        kp0: float,
        ki0: float,
        period: float,
        error_scale: float,
        rate_scale: float,
        dkp_step: float,
        dki_step: float,
    ) -> None:
        super().__init__(kp0, ki0, period)
        self.kp0, self.ki0 = kp0, ki0
        self._scales = (error_scale, rate_scale, dkp_step, dki_step)
        self._prev_error: float | None = None

    def reset(self) -> None:
        super().reset()
        self.kp, self.ki = self.kp0, self.ki0
        self._prev_error = None

    def command(self, force: float, force_d: float) -> float:
        error = force - force_d
        rate = 0.0 if self._prev_error is None else (error - self._prev_error) / self.period
        dkp, dki = fuzzy_gains(error, rate, *self._scales)
        self.kp, self.ki = self.kp0 + dkp, self.ki0 + dki  # (43)
        return super().command(force, force_d)

    def advance(self) -> None:
        self._prev_error = self._error
        super().advance()
