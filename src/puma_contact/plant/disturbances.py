"""The paper's disturbance models, as pure functions of time or velocity.

Compiled with numba: the compiled loop calls them every physics step; Python calls the same
functions."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def joint_friction(
    qd: np.ndarray,
    phi1: float,
    gamma1: float,
    phi2: float,
    gamma2: float,
    phi3: float,
    gamma3: float,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Friction torque F_f(q'), paper (2):
    phi1 (tanh(g1 q') - tanh(g2 q')) + phi2 tanh(g3 q') + phi3 q'."""
    if out is None:
        out = np.empty(qd.size)
    for i in range(qd.size):
        v = qd[i]
        out[i] = phi1 * (np.tanh(gamma1 * v) - np.tanh(gamma2 * v)) + phi2 * np.tanh(gamma3 * v) + phi3 * v
    return out


@njit(cache=True)
def matched_disturbance(t: float, amplitude: float, out: np.ndarray | None = None) -> np.ndarray:
    """tau_d(t) = A [cos 4.5t, sin 3.5t, sin 4.5t], paper (66) with A = 1.5, (67) with A = 5."""
    if out is None:
        out = np.empty(3)
    out[0], out[1], out[2] = amplitude * math.cos(4.5 * t), amplitude * math.sin(3.5 * t), amplitude * math.sin(4.5 * t)
    return out


@njit(cache=True)
def mismatched_disturbance(t: float, out: np.ndarray | None = None) -> np.ndarray:
    """d(t) of paper (65), rad/s:
    [cos 2.5t - 2 cos 3.5t, 2 cos 3.5t - sin 2.5t, sin 2.5t + 2 cos 3.5t]."""
    if out is None:
        out = np.empty(3)
    c25, s25, c35 = math.cos(2.5 * t), math.sin(2.5 * t), math.cos(3.5 * t)
    out[0], out[1], out[2] = c25 - 2.0 * c35, 2.0 * c35 - s25, s25 + 2.0 * c35
    return out


@njit(cache=True)
def mismatched_integral(t: float, out: np.ndarray | None = None) -> np.ndarray:
    """An antiderivative of (65): the slip accumulated from 0 to t is D(t) - D(0), rad."""
    if out is None:
        out = np.empty(3)
    s25, c25, s35 = math.sin(2.5 * t), math.cos(2.5 * t), math.sin(3.5 * t)
    out[0], out[1], out[2] = s25 / 2.5 - 2.0 * s35 / 3.5, 2.0 * s35 / 3.5 + c25 / 2.5, -c25 / 2.5 + 2.0 * s35 / 3.5
    return out


# 2.5, 3.5 and 4.5 rad/s share the period 2 pi / 0.5: offsets beyond it repeat.
COMMON_PERIOD = 2.0 * np.pi / 0.5


def time_offsets(seed: int) -> tuple[float, float]:
    """Time shifts (of d, of tau_d) for a repeat: (0, 0) for seed 0, else seeded uniform draws."""
    if seed == 0:
        return 0.0, 0.0
    rng = np.random.default_rng(seed)
    shift_d, shift_tau = rng.uniform(0.0, COMMON_PERIOD, size=2)
    return float(shift_d), float(shift_tau)
