"""The first-order low-pass filter of the command filter (18)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def filter_decay(time_constant: float, period: float) -> float:
    """exp(-T / T0): how much of the filter's distance to its input remains after a period."""
    return math.exp(-period / time_constant)


@njit(cache=True)
def low_pass_filter(v: np.ndarray, alpha: np.ndarray, decay: float, out: np.ndarray | None = None) -> np.ndarray:
    """One control period of T0 v' + v = alpha, paper (18), v(0) = alpha(0).

    Exact for an input held over the period: v[k+1] = alpha[k] + (v[k] - alpha[k]) exp(-T / T0)
    (`decay` is `filter_decay(T0, T)`). `out` may be v.
    """
    if out is None:
        out = np.empty(v.size)
    for i in range(v.size):
        out[i] = alpha[i] + (v[i] - alpha[i]) * decay
    return out


@njit(cache=True)
def filter_rate(v: np.ndarray, alpha: np.ndarray, time_constant: float, out: np.ndarray | None = None) -> np.ndarray:
    """v' = (alpha - v) / T0, the filter's own derivative, used in place of alpha' (18)."""
    if out is None:
        out = np.empty(v.size)
    for i in range(v.size):
        out[i] = (alpha[i] - v[i]) / time_constant
    return out
