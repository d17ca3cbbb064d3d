"""Input saturation (9) and the auxiliary dynamic system that handles it (26)-(27)."""

from __future__ import annotations

import numpy as np


def saturate(tau: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Input saturation (9): each joint's torque clipped to [-limit, limit]."""
    return np.clip(tau, -limit, limit)


def auxiliary_saturation_system(
    theta: np.ndarray, x2_err: np.ndarray, delta_tau: np.ndarray, k0: np.ndarray, omega: float,
    period: float,
) -> np.ndarray:
    """One control period of the ADS (26): theta[k+1] from theta[k].

    |theta| >= omega: theta' = -K0 theta - (sum |x2~_i dtau_i| + 0.5 dtau'dtau) / |theta|^2 theta + dtau;
    |theta| < omega: theta' = -K0 theta + dtau (deviation D3: the printed 0 never leaves 0).
    The decay terms are stepped implicitly (linearly implicit Euler): the 1/|theta|^2 gain
    reaches 1e4/s and more, far beyond what forward Euler at 1 kHz can integrate.
    """
    norm2 = float(theta @ theta)
    decay = k0.copy()
    if norm2 >= omega * omega:
        excess = float(np.sum(np.abs(x2_err * delta_tau)) + 0.5 * delta_tau @ delta_tau)
        decay = decay + excess / norm2
    return (theta + period * delta_tau) / (1.0 + period * decay)
