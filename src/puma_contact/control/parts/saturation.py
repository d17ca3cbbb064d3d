"""Input saturation (9) and the auxiliary dynamic system that handles it (26)-(27)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def saturate(tau: np.ndarray, limit: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Input saturation (9): each joint's torque clipped to [-limit, limit] (NaN stays NaN)."""
    if out is None:
        out = np.empty(tau.size)
    for i in range(tau.size):
        out[i] = np.minimum(np.maximum(tau[i], -limit[i]), limit[i])
    return out


@njit(cache=True)
def _radius(b: np.ndarray, a: np.ndarray, gain: float) -> float:
    """|theta| of theta = b / (a + gain), componentwise."""
    total = 0.0
    for i in range(b.size):
        total += (b[i] / (a[i] + gain)) ** 2
    return np.sqrt(total)


@njit(cache=True)
def auxiliary_saturation_system(
    theta: np.ndarray,
    x2_err: np.ndarray,
    delta_tau: np.ndarray,
    k0: np.ndarray,
    omega: float,
    period: float,
) -> np.ndarray:
    """One control period of the ADS (26): theta[k+1] from theta[k] (deviation D19).

    |theta| >= omega: theta' = -K0 theta - E / |theta|^2 theta + dtau, E = sum |x2~_i dtau_i| + 0.5 dtau'dtau;
    |theta| < omega: theta' = -K0 theta + dtau (deviation D3: the printed 0 never leaves 0).

    Stepped by backward Euler of the switched law, in Filippov's sense: theta[k+1] =
    b / (1 + T K0 + T g) with b = theta[k] + T dtau, where the radial gain g is 0 inside the
    ball |theta| < omega, E / |theta[k+1]|^2 outside it, and on the sphere |theta| = omega
    whatever in [0, E / omega^2] keeps it there. The first consistent case is taken: inside;
    else outside (the largest radius: a quadratic for one K0, a monotone fixed-point
    iteration for per-joint K0); else on the sphere (closed form for one K0, else bisection
    on g). So, as in continuous time, an excess |dtau| above about 2 omega holds |theta| at
    omega: it cannot jump to T |dtau| and collapse again on the next tick.
    """
    b = theta + period * delta_tau
    a = 1.0 + period * k0
    inside = b / a
    if np.sqrt(np.dot(inside, inside)) < omega:
        return inside
    excess = np.sum(np.abs(x2_err * delta_tau)) + 0.5 * np.dot(delta_tau, delta_tau)
    te = period * excess
    if te == 0.0:
        return inside  # no excess: outside the ball the law is the K0 decay alone
    # Outside: the largest r >= omega with r = |b / (a + T E / r^2)|.
    norm_b = np.sqrt(np.dot(b, b))
    if np.all(a == a[0]):
        # one K0 for all joints (Table 1): a r^2 - |b| r + T E = 0
        disc = norm_b * norm_b - 4.0 * a[0] * te
        if disc >= 0.0:
            r = (norm_b + np.sqrt(disc)) / (2.0 * a[0])
            if r >= omega:
                return b / (a + te / (r * r))
    else:
        # The map is increasing in r and below r at |b| / min(a): iterating from there falls
        # monotonically to the largest fixed point.
        r = norm_b / np.min(a)
        for _ in range(10000):
            r_next = _radius(b, a, te / (r * r))
            if r_next < omega:
                break
            if r - r_next <= 1e-15 * r:
                return b / (a + te / (r_next * r_next))
            r = r_next
    # On the sphere: |b / (a + T g)| = omega for g in [0, E / omega^2], decreasing in g;
    # with one K0 for all joints theta stays parallel to b.
    if np.all(a == a[0]):
        return omega * b / norm_b
    low, high = 0.0, te / (omega * omega)
    for _ in range(100):
        mid = 0.5 * (low + high)
        if _radius(b, a, mid) > omega:
            low = mid
        else:
            high = mid
    return b / (a + high)


@njit(cache=True)
def scale_to_limits(tau: np.ndarray, limit: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """The `scaled` variant of (9): the whole vector shrunk uniformly until every joint is
    within its limit, so its direction is kept (not the paper's; `saturation = scaled`)."""
    ratio = 1.0
    for i in range(tau.size):
        if abs(tau[i]) > limit[i]:
            ratio = min(ratio, limit[i] / abs(tau[i]))
    if out is None:
        out = np.empty(tau.size)
    for i in range(tau.size):
        out[i] = tau[i] * ratio
    return out
