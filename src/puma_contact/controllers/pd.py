"""The PD baseline (61) with the fixed-gain PI force loop."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def pd_law(x1_err: np.ndarray, x1_err_rate: np.ndarray, kp: float, kd: float) -> np.ndarray:
    """tau = -kp x1~ - kd x1~' (61); no gravity compensation, as printed."""
    return -kp * x1_err - kd * x1_err_rate
