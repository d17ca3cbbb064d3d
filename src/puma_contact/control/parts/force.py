"""The force loop along the constrained direction: PI (41) with fixed gains, or (44) with
the fuzzy-scheduled gains (42)-(43); its torque J^T S2 lambda is (45).

Sign (deviation D4): the commanded force into the wall is F_z = -(Kp e + Ki int e dt) with
e = lambda - lambda_d, so the robot pushes harder when it presses too little.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from puma_contact.interfaces import AntiWindup


@njit(cache=True)
def pi_force(error: float, integral: float, kp: float, ki: float) -> float:
    """F_z = -(Kp e + Ki int e dt), paper (41)/(44) with the sign of D4."""
    return -(kp * error + ki * integral)


@njit(cache=True)
def integrate_error(integral: float, error: float, period: float, anti_windup: int, limit: float, hold: bool) -> float:
    """One forward-Euler step of the force loop's int e dt, with its anti-windup (D21).

    none: as printed; clamp: kept within +-limit; conditional: not integrated on a tick
    where `hold` (no contact, or a saturated joint), so a lost contact cannot wind it up.
    """
    if anti_windup == AntiWindup.conditional and hold:
        return integral
    integral = integral + error * period
    if anti_windup == AntiWindup.clamp:
        integral = min(max(integral, -limit), limit)
    return integral


# Rule tables (deviation D6: Tables 2-3 are missing from our copy of the paper).
# Rows: error N, Z, P; columns: error rate N, Z, P; entries in units of the output's P value.
DKP_RULES = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
DKI_RULES = np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 1.0], [0.0, -1.0, -1.0]])


@njit(cache=True)
def memberships(x: float, scale: float) -> tuple[float, float, float]:
    """Triangular fuzzy sets N, Z, P on x / scale, saturated at +-1 (they sum to 1)."""
    u = min(max(x / scale, -1.0), 1.0)
    return max(-u, 0.0), 1.0 - abs(u), max(u, 0.0)


@njit(cache=True)
def fuzzy_gains(
    error: float,
    error_rate: float,
    error_scale: float,
    rate_scale: float,
    dkp_step: float,
    dki_step: float,
) -> tuple[float, float]:
    """(dKp, dKi) of (42): singleton fuzzification, product inference, centre average."""
    of_error, of_rate = memberships(error, error_scale), memberships(error_rate, rate_scale)
    total, kp, ki = 0.0, 0.0, 0.0
    for i in range(3):
        for j in range(3):
            weight = of_error[i] * of_rate[j]
            total += weight
            kp += weight * DKP_RULES[i, j]
            ki += weight * DKI_RULES[i, j]
    return dkp_step * kp / total, dki_step * ki / total
