"""The paper's disturbance models, as pure functions of time or velocity."""

from __future__ import annotations

import math

import numpy as np


def joint_friction(
    qd: np.ndarray,
    phi1: float,
    gamma1: float,
    phi2: float,
    gamma2: float,
    phi3: float,
    gamma3: float,
) -> np.ndarray:
    """Friction torque F_f(q'), paper (2):
    phi1 (tanh(g1 q') - tanh(g2 q')) + phi2 tanh(g3 q') + phi3 q'."""
    return phi1 * (np.tanh(gamma1 * qd) - np.tanh(gamma2 * qd)) + phi2 * np.tanh(gamma3 * qd) + phi3 * qd


def matched_disturbance(t: float, amplitude: float) -> np.ndarray:
    """tau_d(t) = A [cos 4.5t, sin 3.5t, sin 4.5t], paper (66) with A = 1.5, (67) with A = 5."""
    # math.sin and math.cos give the same doubles as numpy's, at a fraction of the call cost.
    return amplitude * np.array([math.cos(4.5 * t), math.sin(3.5 * t), math.sin(4.5 * t)])


def mismatched_disturbance(t: float) -> np.ndarray:
    """d(t) of paper (65), rad/s:
    [cos 2.5t - 2 cos 3.5t, 2 cos 3.5t - sin 2.5t, sin 2.5t + 2 cos 3.5t]."""
    c25, s25, c35 = math.cos(2.5 * t), math.sin(2.5 * t), math.cos(3.5 * t)
    return np.array([c25 - 2.0 * c35, 2.0 * c35 - s25, s25 + 2.0 * c35])


def mismatched_integral(t: float) -> np.ndarray:
    """An antiderivative of (65): the slip accumulated from 0 to t is D(t) - D(0), rad."""
    s25, c25, s35 = math.sin(2.5 * t), math.cos(2.5 * t), math.sin(3.5 * t)
    return np.array([s25 / 2.5 - 2.0 * s35 / 3.5, 2.0 * s35 / 3.5 + c25 / 2.5, -c25 / 2.5 + 2.0 * s35 / 3.5])


# 2.5, 3.5 and 4.5 rad/s share the period 2 pi / 0.5: offsets beyond it repeat.
COMMON_PERIOD = 2.0 * np.pi / 0.5


def time_offsets(seed: int) -> tuple[float, float]:
    """Time shifts (of d, of tau_d) for a repeat: (0, 0) for seed 0, else seeded uniform draws."""
    if seed == 0:
        return 0.0, 0.0
    rng = np.random.default_rng(seed)
    shift_d, shift_tau = rng.uniform(0.0, COMMON_PERIOD, size=2)
    return float(shift_d), float(shift_tau)
