"""The RBF neural network (10)-(12) and its adaptive law (25)."""

from __future__ import annotations

import numpy as np


def diagonal_centres(nodes: int, low: float, high: float) -> np.ndarray:
    """Node j's centre is c_j (1, ..., 1), c_j = linspace(low, high, nodes) (deviation D6)."""
    return np.linspace(low, high, nodes)


def rbf_features(z: np.ndarray, centres: np.ndarray, width: float) -> np.ndarray:
    """Gaussian basis S(Z), paper (11): s_j = exp(-|Z - beta_j|^2 / eta^2), beta_j = c_j (1..1).

    |Z - c 1|^2 = |Z|^2 - 2 c sum(Z) + n c^2, so the diagonal layout costs O(n + l); the
    expansion can round below 0 at a centre, hence the clamp.
    """
    n = z.size
    dist2 = np.maximum(z @ z - 2.0 * centres * z.sum() + n * centres * centres, 0.0)
    return np.exp(-dist2 / (width * width))


def adaptive_law(
    weights: np.ndarray, features: np.ndarray, x2_err: np.ndarray, gain: float, leakage: float
) -> np.ndarray:
    """W_i' = -P (S(Z) x2~_i + sigma W_i), paper (25); weights is (n_joints, l)."""
    return -gain * (np.outer(x2_err, features) + leakage * weights)
