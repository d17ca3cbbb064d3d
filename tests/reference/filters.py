"""The first-order low-pass filter of the command filter (18)."""

from __future__ import annotations

import math

import numpy as np


class LowPassFilter:
    """T0 v' + v = alpha, v(0) = alpha(0), paper (18).

    Discretised exactly for an input held over each control period:
    v[k+1] = alpha[k] + (v[k] - alpha[k]) exp(-T / T0). The derivative v' = (alpha - v) / T0
    is the filter's own, used in place of alpha' (the point of the command filter).
    """

    def __init__(self, time_constant: float, period: float, size: int) -> None:
        self.time_constant = time_constant
        self._decay = math.exp(-period / time_constant)
        self.value = np.zeros(size)
        self._started = False

    def reset(self) -> None:
        self.value[:] = 0.0
        self._started = False

    def output(self, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(v, v') for this tick's input; the first call sets v(0) = alpha(0)."""
        if not self._started:
            self.value = np.array(alpha, dtype=float)
            self._started = True
        return self.value, (alpha - self.value) / self.time_constant

    def advance(self, alpha: np.ndarray) -> None:
        self.value = alpha + (self.value - alpha) * self._decay
