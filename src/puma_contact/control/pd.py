"""The PD baseline (61) with the fixed-gain PI force loop."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numba import njit

from puma_contact.robot.mjc import MjFunctions
from puma_contact.robot.model import NominalArrays
from puma_contact.settings import ControlSettings

if TYPE_CHECKING:  # built from the kinds' `Params` and `State`, this one's included
    from puma_contact.control.state import ControllerParams, ControllerState


class Params(NamedTuple):
    """PD's own fields of `ControllerParams`."""

    pd_kp: float  # (61)
    pd_kd: float


@njit(cache=True)
def pd_law(
    x1_err: np.ndarray, x1_err_rate: np.ndarray, kp: float, kd: float, out: np.ndarray | None = None
) -> np.ndarray:
    """tau = -kp x1~ - kd x1~' (61); no gravity compensation, as printed."""
    if out is None:
        out = np.empty(x1_err.size)
    for i in range(x1_err.size):
        out[i] = -kp * x1_err[i] - kd * x1_err_rate[i]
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
    """The kind's position law, into st.tau_cmd: (61) from x1~ and x1~' already in `st`."""
    pd_law(st.x1_err, st.x1_err_rate, par.pd_kp, par.pd_kd, st.tau_cmd)


def params(config: ControlSettings) -> dict[str, Any]:
    """PD's own fields of `ControllerParams`: kp, kd of (61)."""
    return {"pd_kp": config.pd.kp, "pd_kd": config.pd.kd}
