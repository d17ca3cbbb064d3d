"""Input saturation (9) and the auxiliary dynamic system that handles it (26)-(27)."""

from __future__ import annotations

import numpy as np
from numba import njit

from puma_contact.linalg import dot


@njit(cache=True)
def saturate(tau: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Input saturation (9): each joint's torque clipped to [-limit, limit]."""
    return np.minimum(np.maximum(tau, -limit), limit)


@njit(cache=True)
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
    norm2 = dot(theta, theta)
    decay = k0.copy()
    if norm2 >= omega * omega:
        excess = np.sum(np.abs(x2_err * delta_tau)) + 0.5 * dot(delta_tau, delta_tau)
        decay = decay + excess / norm2
    return (theta + period * delta_tau) / (1.0 + period * decay)


@njit(cache=True)
def scale_to_limits(tau: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """The `scaled` variant of (9): the whole vector shrunk uniformly until every joint is
    within its limit, so its direction is kept (not the paper's; `saturation = scaled`)."""
    ratio = 1.0
    for i in range(tau.size):
        if abs(tau[i]) > limit[i]:
            ratio = min(ratio, limit[i] / abs(tau[i]))
    return tau * ratio


SATURATION_MODES = {"per_joint": False, "scaled": True}  # name -> scaled flag
