"""The force loop along the constrained direction: PI (41) with fixed or fuzzy gains (42)-(45).

Sign (deviation D4): the commanded force into the wall is F_z = -(Kp e + Ki int e dt) with
e = lambda - lambda_d, so the robot pushes harder when it presses too little.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def pi_force(error: float, integral: float, kp: float, ki: float) -> float:
    """F_z = -(Kp e + Ki int e dt), paper (41)/(44) with the sign of D4."""
    return -(kp * error + ki * integral)


# Rule tables (deviation D6: Tables 2-3 are missing from our copy of the paper).
# Rows: error N, Z, P; columns: error rate N, Z, P; entries in units of the output's P value.
DKP_RULES = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
DKI_RULES = np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 1.0], [0.0, -1.0, -1.0]])


@njit(cache=True)
def memberships(x: float, scale: float) -> np.ndarray:
    """Triangular fuzzy sets N, Z, P on x / scale, saturated at +-1 (they sum to 1)."""
    u = min(max(x / scale, -1.0), 1.0)
    return np.array([max(-u, 0.0), 1.0 - abs(u), max(u, 0.0)])


@njit(cache=True)
def fuzzy_gains(
    error: float, error_rate: float, error_scale: float, rate_scale: float, dkp_step: float,
    dki_step: float,
) -> tuple[float, float]:
    """(dKp, dKi) of (42): singleton fuzzification, product inference, centre average."""
    weights = np.outer(memberships(error, error_scale), memberships(error_rate, rate_scale))
    total = weights.sum()
    return (
        dkp_step * np.sum(weights * DKP_RULES) / total,
        dki_step * np.sum(weights * DKI_RULES) / total,
    )
