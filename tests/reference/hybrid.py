"""The hybrid force/position structure (EXPERIMENT.md section 6, deviation D1).

The constrained direction is world z, S2 = diag(0, 0, 1), S1 = I - S2. In `projected` mode
the position loop sees no error along z; in `literal` mode (the paper's form) it sees the
whole joint error and fights the wall.
"""

from __future__ import annotations

import numpy as np

S2 = np.diag([0.0, 0.0, 1.0])
S1 = np.eye(3) - S2


def position_error(
    mode: str,
    cartesian: bool,
    q: np.ndarray,
    q_d: np.ndarray,
    tcp: np.ndarray,
    tcp_d: np.ndarray,
    jac: np.ndarray,
) -> np.ndarray:
    """The joint-space position error x1~ (14) that the position loop acts on.

    projected, Cartesian task: J^-1 S1 (p(q) - p_d); projected, joint task: J^-1 S1 J (q - q_d);
    literal: q - q_d.
    """
    if mode == "literal":
        return q - q_d
    task_error = tcp - tcp_d if cartesian else jac @ (q - q_d)
    return np.linalg.solve(jac, S1 @ task_error)


def force_torque(jac: np.ndarray, force_z: float) -> np.ndarray:
    """tau_lambda = J^T S2 F (45) for a Cartesian force F = (0, 0, F_z)."""
    return force_z * jac[2]
