"""Observers of the mismatched disturbance d(t) of x1' = x2 + d (4)."""

from __future__ import annotations

import numpy as np
from numba import njit

from puma_contact.interfaces import Observer


@njit(cache=True)
def mdo_rate(
    gain: np.ndarray, gamma: np.ndarray, psi_tau: np.ndarray, d_hat: np.ndarray, out: np.ndarray | None = None
) -> np.ndarray:
    """delta' = -L (Gamma + Psi tau) - L d^, the printed MDO (31).

    With d^ = delta + L x1~' it gives d^' = L (d' - d^), i.e. d^ = L s / (s + L) d
    (deviation D2), not d^ -> d.
    """
    if out is None:
        out = np.empty(d_hat.size)
    for i in range(d_hat.size):
        out[i] = -gain[i] * (gamma[i] + psi_tau[i]) - gain[i] * d_hat[i]
    return out


@njit(cache=True)
def standard_rate(gain: np.ndarray, x2: np.ndarray, d_hat: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """delta' = -L (x2 + d^) of the standard observer d^ = delta + L x1: d^ = L / (s + L) d."""
    if out is None:
        out = np.empty(d_hat.size)
    for i in range(d_hat.size):
        out[i] = -gain[i] * (x2[i] + d_hat[i])
    return out


@njit(cache=True)
def observer_signal(
    kind: int, gain: np.ndarray, q: np.ndarray, x1_err_rate: np.ndarray, out: np.ndarray | None = None
) -> np.ndarray:
    """N of d^ = delta + N: L x1~' for the MDO (31), L x1 for the standard observer."""
    if out is None:
        out = np.empty(q.size)
    x = x1_err_rate if kind == Observer.mdo else q
    for i in range(q.size):
        out[i] = gain[i] * x[i]
    return out


@njit(cache=True)
def disturbance_observer(delta: np.ndarray, signal: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """d^ = delta + N, paper (31); delta starts at -N so that d^(0) = 0."""
    if out is None:
        out = np.empty(delta.size)
    for i in range(delta.size):
        out[i] = delta[i] + signal[i]
    return out
