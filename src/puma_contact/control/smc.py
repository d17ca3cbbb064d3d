"""The sliding-mode baseline (62) with the fixed-gain PI force loop."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any, NamedTuple

import numpy as np
from numba import njit

from puma_contact.control.parts.hybrid import shared_internals
from puma_contact.control.parts.linalg import put
from puma_contact.control.state import SHARED_INTERNALS, Joints, internal_offsets, slots
from puma_contact.robot.mjc import MjFunctions
from puma_contact.robot.model import NominalArrays
from puma_contact.robot.nominal import nominal_coriolis
from puma_contact.settings import ControlSettings

if TYPE_CHECKING:  # built from the kinds' `Params` and `State`, this one's included
    from puma_contact.control.state import ControllerParams, ControllerState

INTERNALS = SHARED_INTERNALS + (("s", 3),)  # the sliding surface beyond the shared ones
AT = internal_offsets(INTERNALS)
W = slots(("x2_minus_s", "coriolis"))  # rows of State.smc_work: the law's intermediate 3-vectors


class Params(NamedTuple):
    """SMC's own fields of `ControllerParams`."""

    ks1: np.ndarray  # (62)
    ks2: np.ndarray


class State(NamedTuple):
    """SMC's own fields of `ControllerState`."""

    s: Joints  # the sliding surface (62) of this tick
    smc_work: Annotated[np.ndarray, len(W), 3]  # the tick's intermediate vectors, rows W


@njit(cache=True)
def sliding_surface(
    x1_err: np.ndarray, x1_err_rate: np.ndarray, ks1: np.ndarray, out: np.ndarray | None = None
) -> np.ndarray:
    """s = x1~' + ks1 x1~, paper (62)."""
    if out is None:
        out = np.empty(x1_err.size)
    for i in range(x1_err.size):
        out[i] = x1_err_rate[i] + ks1[i] * x1_err[i]
    return out


@njit(cache=True)
def smc_law(
    inertia: np.ndarray,
    coriolis_x2_minus_s: np.ndarray,
    gravity: np.ndarray,
    qdd_d: np.ndarray,
    x1_err_rate: np.ndarray,
    s: np.ndarray,
    ks1: np.ndarray,
    ks2: np.ndarray,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """tau = M0 (x_d'' - ks1 x1~') + C0 (x2 - s) + G0 - ks2 sgn(s), (62) read with ks1 (D5)."""
    if out is None:
        out = np.empty(s.size)
    a0, a1, a2 = (
        qdd_d[0] - ks1[0] * x1_err_rate[0],
        qdd_d[1] - ks1[1] * x1_err_rate[1],
        qdd_d[2] - ks1[2] * x1_err_rate[2],
    )
    for i in range(3):
        inertial = inertia[i, 0] * a0 + inertia[i, 1] * a1 + inertia[i, 2] * a2
        out[i] = inertial + coriolis_x2_minus_s[i] + gravity[i] - ks2[i] * np.sign(s[i])
    return out


@njit(cache=True, inline="always")
def law(
    fns: MjFunctions,
    nom: NominalArrays,
    par: ControllerParams,
    st: ControllerState,
    q: np.ndarray,
    qd: np.ndarray,
    qd_d: np.ndarray,
    qdd_d: np.ndarray,
) -> None:
    """The kind's position law, into st.tau_cmd: (62) with C0 at x2 - s."""
    sliding_surface(st.x1_err, st.x1_err_rate, par.ks1, st.s)
    x2_minus_s = st.smc_work[W.x2_minus_s]
    for i in range(3):
        x2_minus_s[i] = qd[i] - st.s[i]
    coriolis = nominal_coriolis(fns, nom, x2_minus_s, st.smc_work[W.coriolis])
    smc_law(nom.M, coriolis, nom.G, qdd_d, st.x1_err_rate, st.s, par.ks1, par.ks2, st.tau_cmd)


@njit(cache=True, inline="always")
def write_internals(par: ControllerParams, st: ControllerState, out: np.ndarray) -> None:
    """INTERNALS into `out`: the shared ones, then the sliding surface."""
    shared_internals(st, out)
    put(out, AT.s, st.s)


def params(config: ControlSettings) -> dict[str, Any]:
    """SMC's own fields of `ControllerParams`: ks1, ks2 of (62)."""
    return {"ks1": np.array(config.smc.ks1), "ks2": np.array(config.smc.ks2)}
