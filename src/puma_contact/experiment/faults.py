"""Runtime faults: states from which a run cannot honestly go on (issue: reliability).

`check_faults` runs once per control tick in the compiled loop and returns a fault code
(0: none); `describe` turns it into the message. The loop then ends the run cleanly
(recording closed with that status, exit code 3 from the CLI).
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np
from numba import njit

from puma_contact.plant.plant import PLATE_TRAVEL, Plant
from puma_contact.robot.model import N_JOINTS
from puma_contact.settings import FaultSettings

# MuJoCo warnings that mean the physics is no longer trustworthy.
FATAL_WARNINGS = {
    mujoco.mjtWarning.mjWARN_BADQACC: "bad qacc (MuJoCo reset the state)",
    mujoco.mjtWarning.mjWARN_BADQPOS: "bad qpos",
    mujoco.mjtWarning.mjWARN_BADQVEL: "bad qvel",
    mujoco.mjtWarning.mjWARN_BADCTRL: "bad ctrl",
    mujoco.mjtWarning.mjWARN_CONTACTFULL: "contact buffer full",
    mujoco.mjtWarning.mjWARN_CNSTRFULL: "constraint buffer full",
}

# Fault codes of check_faults.
NO_FAULT, NON_FINITE, WARNING, JOINT_RANGE, PLATE_STOP, CONTACT_LOST = range(6)


class FaultChecks(NamedTuple):
    """What check_faults reads: the plant's views and the limits from the settings."""

    warnings: np.ndarray  # MuJoCo's warning counters (a strided view of MjData)
    warning_index: np.ndarray  # which of them are fatal
    qpos: np.ndarray
    q_range: np.ndarray  # (3, 2)
    joint_limits: bool
    margin: float  # rad beyond the range that is a fault
    plate_qpos: int
    into: float  # +1 wall above, -1 below
    plate_travel: float  # the far end of the plate's travel, m (0: no plate)
    stop_margin: float
    max_lost_ticks: int  # continuous ticks without force beyond which it is a fault (-1: off)
    grace: float  # contact loss counts after this time, s
    lost_ticks: np.ndarray  # (1,) the count so far


def fault_checks(f: FaultSettings, plant: Plant) -> FaultChecks:
    """What check_faults reads: the plant's views and the limits of `f`."""
    travel = 0.0 if plant.spring else PLATE_TRAVEL
    return FaultChecks(
        plant.fatal_warnings(),
        np.array([int(w) for w in FATAL_WARNINGS], dtype=np.int64),
        plant.data.qpos,
        plant.model.jnt_range[:N_JOINTS].copy(),
        bool(plant.joint_limits),
        f.joint_limit_margin,
        plant.arrays.plate_qpos,
        plant.into,
        travel,
        f.plate_stop_margin,
        # Counted in whole ticks: summing the period would drift past the limit a tick early.
        round(f.max_contact_loss / f.control_period) if f.max_contact_loss > 0 else -1,
        f.contact_grace,
        np.zeros(1, dtype=np.int64),
    )


@njit(cache=True, inline="always")
def check_faults(fc: FaultChecks, t: float, force: float) -> tuple[int, int, float]:
    """(code, index, value) of the first fault found at this tick, or (NO_FAULT, 0, 0)."""
    for i in range(fc.warning_index.size):
        if fc.warnings[fc.warning_index[i]] > 0:
            return WARNING, i, 0.0
    if fc.joint_limits:
        worst, joint = 0.0, 0
        for j in range(N_JOINTS):
            q = fc.qpos[j]
            excess = max(fc.q_range[j, 0] - q, 0.0) + max(q - fc.q_range[j, 1], 0.0)
            if excess > worst:
                worst, joint = excess, j
        if worst > fc.margin:
            return JOINT_RANGE, joint, worst
    if fc.plate_travel > 0.0 and fc.into * fc.qpos[fc.plate_qpos] >= fc.plate_travel - fc.stop_margin:
        return PLATE_STOP, 0, 0.0
    if fc.max_lost_ticks >= 0 and t >= fc.grace:
        fc.lost_ticks[0] = fc.lost_ticks[0] + 1 if force <= 0.0 else 0
        if fc.lost_ticks[0] > fc.max_lost_ticks:
            return CONTACT_LOST, 0, 0.0
    return NO_FAULT, 0, 0.0


def plate_stop_text(travel: float, margin: float, t: float) -> str:
    """The plate-stop fault in physical terms: the probe pressed the spring-mounted plate to the end of its slide."""
    return (
        f"the probe pushed the wall's plate {travel - margin:g} m in, to the end of its {travel:g} m travel "
        f"(a hard stop, no longer a spring) at t={t:.3f} s"
    )


def describe(code: int, index: int, value: float, t: float, f: FaultSettings) -> str:
    """The one-line message of a fault code."""
    if code == NON_FINITE:
        return f"non-finite state or torque at t={t:.3f} s"
    if code == WARNING:
        return f"MuJoCo warning: {list(FATAL_WARNINGS.values())[index]} at t={t:.3f} s"
    if code == JOINT_RANGE:
        return f"joint {index + 1} is {value:.3f} rad beyond its range at t={t:.3f} s"
    if code == PLATE_STOP:
        return plate_stop_text(PLATE_TRAVEL, f.plate_stop_margin, t)
    return f"contact lost for more than {f.max_contact_loss:g} s at t={t:.3f} s"
