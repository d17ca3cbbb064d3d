"""The backstepping baseline (63) with the fixed-gain PI force loop."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numba import njit

from puma_contact.control.state import Joints
from puma_contact.robot.mjc import MjFunctions
from puma_contact.robot.model import NominalArrays
from puma_contact.robot.nominal import nominal_coriolis_qd
from puma_contact.settings import ControlSettings

if TYPE_CHECKING:  # built from the kinds' `Params` and `State`, this one's included
    from puma_contact.control.state import ControllerParams, ControllerState


class Params(NamedTuple):
    """Backstepping's own fields of `ControllerParams`."""

    kb1: np.ndarray  # (63)
    kb2: np.ndarray


class State(NamedTuple):
    """Backstepping's own fields of `ControllerState`: a scratch vector, no state between ticks."""

    coriolis_x2: Joints  # C0(q, q') q' of this tick


@njit(cache=True)
def backstepping_law(
    inertia: np.ndarray,
    coriolis_x2: np.ndarray,
    gravity: np.ndarray,
    x1_err: np.ndarray,
    x2: np.ndarray,
    qd_d: np.ndarray,
    qdd_d: np.ndarray,
    kb1: np.ndarray,
    kb2: np.ndarray,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """tau = M x_d'' + (C - kb2 - M kb1) x2 + G - (kb1 kb2 + I) x1~ + (M kb1 + kb2) x_d', (63).

    M, C, G from the nominal model; x2 is the measured joint rate, as printed.
    """
    if out is None:
        out = np.empty(x2.size)
    for i in range(3):
        m_qdd = m_x2 = m_qd = 0.0
        for j in range(3):
            m_qdd += inertia[i, j] * qdd_d[j]
            m_x2 += inertia[i, j] * (kb1[j] * x2[j])
            m_qd += inertia[i, j] * (kb1[j] * qd_d[j])
        out[i] = (
            m_qdd
            + coriolis_x2[i]
            - kb2[i] * x2[i]
            - m_x2
            + gravity[i]
            - (kb1[i] * kb2[i] + 1.0) * x1_err[i]
            + m_qd
            + kb2[i] * qd_d[i]
        )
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
    """The kind's position law, into st.tau_cmd: (63) with C0 at the measured q'."""
    coriolis = nominal_coriolis_qd(fns, nom, st.coriolis_x2)
    backstepping_law(nom.M, coriolis, nom.G, st.x1_err, qd, qd_d, qdd_d, par.kb1, par.kb2, st.tau_cmd)


def params(config: ControlSettings) -> dict[str, Any]:
    """Backstepping's own fields of `ControllerParams`: kb1, kb2 of (63)."""
    b = config.backstepping
    return {"kb1": np.array(b.kb1), "kb2": np.array(b.kb2)}
