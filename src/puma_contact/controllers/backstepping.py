"""The backstepping baseline (63) with the fixed-gain PI force loop."""

from __future__ import annotations

import numpy as np
from numba import njit

from puma_contact.linalg import matvec


@njit(cache=True)
def backstepping_law(
    inertia: np.ndarray,
    coriolis_x2: np.ndarray,
    gravity: np.ndarray,
    x1_err: np.ndarray,
    x2: np.ndarray,
    qd_d: np.ndarray,
    qdd_d: np.ndarray,
    kb1: np.ndarray,
    kb2: np.ndarray,
) -> np.ndarray:
    """tau = M x_d'' + (C - kb2 - M kb1) x2 + G - (kb1 kb2 + I) x1~ + (M kb1 + kb2) x_d', (63).

    M, C, G from the nominal model; x2 is the measured joint rate, as printed.
    """
    return (
        matvec(inertia, qdd_d)
        + coriolis_x2
        - kb2 * x2
        - matvec(inertia, kb1 * x2)
        + gravity
        - (kb1 * kb2 + 1.0) * x1_err
        + matvec(inertia, kb1 * qd_d)
        + kb2 * qd_d
    )
