"""The hybrid force/position structure (EXPERIMENT.md section 6, deviation D1).

The constrained direction is world z, S2 = diag(0, 0, 1), S1 = I - S2. In `projected` mode
the position loop sees no error along z; in `literal` mode (the paper's form) it sees the
whole joint error and fights the wall.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from puma_contact.control.parts.linalg import put, solve3
from puma_contact.control.state import FORCE_CMD, INTEGRAL, SHARED_INTERNALS, internal_offsets

if TYPE_CHECKING:  # built from the kinds' `State` (control/state.py)
    from puma_contact.control.state import ControllerState

SHARED_AT = internal_offsets(SHARED_INTERNALS)  # where each shared internal group starts


@njit(cache=True)
def position_error(
    literal: bool,
    cartesian: bool,
    q: np.ndarray,
    q_d: np.ndarray,
    tcp: np.ndarray,
    tcp_d: np.ndarray,
    jac: np.ndarray,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """The joint-space position error x1~ (14) that the position loop acts on.

    projected, Cartesian task: J^-1 S1 (p(q) - p_d); projected, joint task: J^-1 S1 J (q - q_d);
    literal: q - q_d.
    """
    if out is None:
        out = np.empty(3)
    d0, d1, d2 = q[0] - q_d[0], q[1] - q_d[1], q[2] - q_d[2]
    if literal:
        out[0], out[1], out[2] = d0, d1, d2
        return out
    for i in range(2):
        out[i] = tcp[i] - tcp_d[i] if cartesian else jac[i, 0] * d0 + jac[i, 1] * d1 + jac[i, 2] * d2
    out[2] = 0.0  # S1 removes the constrained direction z
    return solve3(jac, out, out)


@njit(cache=True)
def force_torque(jac: np.ndarray, force_in: float, into: float, out: np.ndarray | None = None) -> np.ndarray:
    """tau_lambda = J^T S2 F (45) for a force F_in pushed into the wall: F = (0, 0, into F_in),
    into = +1 for a wall above (pressed upward), -1 for a table below."""
    if out is None:
        out = np.empty(3)
    for i in range(3):
        out[i] = into * force_in * jac[2, i]
    return out


@njit(cache=True, inline="always")
def shared_internals(st: ControllerState, out: np.ndarray) -> None:
    """SHARED_INTERNALS into `out`: a kind without internals of its own records these."""
    put(out, SHARED_AT.x1_err, st.x1_err)
    put(out, SHARED_AT.x1_err_rate, st.x1_err_rate)
    out[SHARED_AT.force_cmd] = st.force[FORCE_CMD]
    out[SHARED_AT.force_integral] = st.force[INTEGRAL]
