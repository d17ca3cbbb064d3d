"""The sliding-mode baseline (62) with the fixed-gain PI force loop."""

from __future__ import annotations

import numpy as np
from numba import njit

from puma_contact.linalg import matvec

INTERNALS = (("s", 3),)  # beyond the shared ones


@njit(cache=True)
def sliding_surface(x1_err: np.ndarray, x1_err_rate: np.ndarray, ks1: np.ndarray) -> np.ndarray:
    """s = x1~' + ks1 x1~, paper (62)."""
    return x1_err_rate + ks1 * x1_err


@njit(cache=True)
def smc_law(
    inertia: np.ndarray,
    coriolis_x2_minus_s: np.ndarray,
    gravity: np.ndarray,
    qdd_d: np.ndarray,
    x1_err_rate: np.ndarray,
    s: np.ndarray,
    ks1: np.ndarray,
    ks2: np.ndarray,
) -> np.ndarray:
    """tau = M0 (x_d'' - ks1 x1~') + C0 (x2 - s) + G0 - ks2 sgn(s), (62) read with ks1 (D5)."""
    return matvec(inertia, qdd_d - ks1 * x1_err_rate) + coriolis_x2_minus_s + gravity - ks2 * np.sign(s)
