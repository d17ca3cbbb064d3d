"""Input saturation (9) and the auxiliary dynamic system that handles it (26)-(27)."""

from __future__ import annotations

import numpy as np


def saturate(tau: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Input saturation (9): each joint's torque clipped to [-limit, limit]."""
    return np.clip(tau, -limit, limit)


def auxiliary_saturation_system(
    theta: np.ndarray,
    x2_err: np.ndarray,
    delta_tau: np.ndarray,
    k0: np.ndarray,
    omega: float,
    period: float,
) -> np.ndarray:
    """One control period of the ADS (26), backward Euler of the switched law (D19).

    The reference for the compiled version: the same three cases (inside the ball, outside
    it, on the sphere |theta| = omega), the outside radius and the sphere's gain found
    with scipy's root finder instead of the compiled fixed-point iteration and bisection.
    """
    from scipy.optimize import brentq

    b = theta + period * delta_tau
    a = 1.0 + period * k0
    inside = b / a
    if np.linalg.norm(inside) < omega:
        return inside
    te = period * float(np.sum(np.abs(x2_err * delta_tau)) + 0.5 * delta_tau @ delta_tau)
    if te == 0.0:
        return inside

    def radius(gain: float) -> float:
        return float(np.linalg.norm(b / (a + gain)))

    # outside: the largest r >= omega with r = radius(T E / r^2)
    high = float(np.linalg.norm(b) / a.min())

    def fixed(r: float) -> float:
        return radius(te / (r * r)) - r

    grid = np.geomspace(omega, high, 400)
    values = [fixed(r) for r in grid]
    for k in range(len(grid) - 1, 0, -1):
        if values[k - 1] >= 0.0 >= values[k]:
            r = brentq(fixed, grid[k - 1], grid[k], xtol=1e-16, rtol=1e-15)
            return b / (a + te / (r * r))
    gain = brentq(lambda g: radius(g) - omega, 0.0, te / (omega * omega), xtol=1e-16, rtol=1e-15)
    return b / (a + gain)
