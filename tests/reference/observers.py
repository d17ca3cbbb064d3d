"""Observers of the mismatched disturbance d(t) of x1' = x2 + d (4)."""

from __future__ import annotations

import numpy as np


def mdo_rate(gain: np.ndarray, gamma: np.ndarray, psi_tau: np.ndarray, d_hat: np.ndarray) -> np.ndarray:
    """delta' = -L (Gamma + Psi tau) - L d^, the printed MDO (31).

    With d^ = delta + L x1~' it gives d^' = L (d' - d^), i.e. d^ = L s / (s + L) d
    (deviation D2), not d^ -> d.
    """
    return -gain * (gamma + psi_tau) - gain * d_hat


def standard_rate(gain: np.ndarray, x2: np.ndarray, d_hat: np.ndarray) -> np.ndarray:
    """delta' = -L (x2 + d^) of the standard observer d^ = delta + L x1: d^ = L / (s + L) d."""
    return -gain * (x2 + d_hat)


class DisturbanceObserver:
    """d^ of (31) as printed ('mdo') or the standard nonlinear observer ('standard').

    The state delta starts so that d^(0) = 0, and steps by forward Euler.
    """

    def __init__(self, kind: str, gain: np.ndarray, period: float) -> None:
        self.kind, self.gain, self.period = kind, np.asarray(gain, dtype=float), period
        self.delta = np.zeros_like(self.gain)
        self.estimate = np.zeros_like(self.gain)
        self._started = False

    def reset(self) -> None:
        self.delta[:] = 0.0
        self.estimate[:] = 0.0
        self._started = False

    def _signal(self, q: np.ndarray, x1_err_rate: np.ndarray) -> np.ndarray:
        """N of d^ = delta + N: L x1~' for the MDO, L x1 for the standard observer."""
        return self.gain * (x1_err_rate if self.kind == "mdo" else q)

    def disturbance_observer(self, q: np.ndarray, x1_err_rate: np.ndarray) -> np.ndarray:
        """d^ = delta + N at this tick."""
        n = self._signal(q, x1_err_rate)
        if not self._started:
            self.delta = -n
            self._started = True
        self.estimate = self.delta + n
        return self.estimate

    def advance(self, qd: np.ndarray, gamma: np.ndarray, psi_tau: np.ndarray) -> None:
        if self.kind == "mdo":
            rate = mdo_rate(self.gain, gamma, psi_tau, self.estimate)
        else:
            rate = standard_rate(self.gain, qd, self.estimate)
        self.delta = self.delta + self.period * rate
