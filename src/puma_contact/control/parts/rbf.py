"""The RBF neural network (10)-(12) and its adaptive law (25)."""

from __future__ import annotations

import numpy as np
from numba import njit

from puma_contact.control.parts.linalg import dot

UNDERFLOW = -746.0  # exp(x) == 0.0 in double precision for every x below this


def diagonal_centres(nodes: int, low: float, high: float) -> np.ndarray:
    """Node j's centre is c_j (1, ..., 1), c_j = linspace(low, high, nodes) (deviation D6)."""
    return np.linspace(low, high, nodes)


@njit(cache=True)
def rbf_features(z: np.ndarray, centres: np.ndarray, width: float, out: np.ndarray | None = None) -> np.ndarray:
    """Gaussian basis S(Z), paper (11): s_j = exp(-|Z - beta_j|^2 / eta^2), beta_j = c_j (1..1).

    |Z - c 1|^2 = |Z|^2 - 2 c sum(Z) + n c^2, so the diagonal layout costs O(n + l); the
    expansion can round below 0 at a centre, hence the clamp. Written into `out` if given.
    """
    if out is None:
        out = np.empty(centres.size)
    n, zz, total = z.size, dot(z, z), z.sum()
    for j in range(centres.size):
        c = centres[j]
        exponent = -max(zz - 2.0 * c * total + n * c * c, 0.0) / (width * width)
        # exp underflows to exactly 0 below about -745, and libm's underflow path is slow
        out[j] = np.exp(exponent) if exponent > UNDERFLOW else 0.0
    return out


@njit(cache=True)
def adaptive_law(
    weights: np.ndarray,
    features: np.ndarray,
    x2_err: np.ndarray,
    gain: float,
    leakage: float,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """W_i' = -P (S(Z) x2~_i + sigma W_i), paper (25); weights is (n_joints, l)."""
    if out is None:
        out = np.empty(weights.shape)
    for i in range(weights.shape[0]):
        for j in range(weights.shape[1]):
            out[i, j] = -gain * (x2_err[i] * features[j] + leakage * weights[i, j])
    return out
