"""Runtime faults: states from which a run cannot honestly go on (issue: reliability).

Each check raises RunFault with the fault and the simulated time; the loop then ends the
run cleanly (recording closed with that status, exit code 3 from the CLI).
"""

from __future__ import annotations

import mujoco
import numpy as np

from puma_contact.experiment.faults import plate_stop_text
from puma_contact.settings import Settings
from reference.plant import Plant

# MuJoCo warnings that mean the physics is no longer trustworthy.
FATAL_WARNINGS = {
    mujoco.mjtWarning.mjWARN_BADQACC: "bad qacc (MuJoCo reset the state)",
    mujoco.mjtWarning.mjWARN_BADQPOS: "bad qpos",
    mujoco.mjtWarning.mjWARN_BADQVEL: "bad qvel",
    mujoco.mjtWarning.mjWARN_BADCTRL: "bad ctrl",
    mujoco.mjtWarning.mjWARN_CONTACTFULL: "contact buffer full",
    mujoco.mjtWarning.mjWARN_CNSTRFULL: "constraint buffer full",
}


class RunFault(RuntimeError):
    """The simulation reached a state from which the run cannot go on."""


class FaultMonitor:
    """Checks the plant once per control tick."""

    def __init__(self, settings: Settings, plant: Plant) -> None:
        f = settings["faults"]
        self._plant = plant
        self._margin = f["joint_limit_margin"]
        self._max_loss = f["max_contact_loss"]
        # Counted in whole ticks: summing the period would drift past the limit a tick early.
        self._max_lost_ticks = round(self._max_loss / settings["control_period"])
        self._grace = settings["metrics"]["contact_grace"]
        self._stop_margin = f["plate_stop_margin"]
        self._lost_ticks = 0
        self._warning_index = np.array([int(w) for w in FATAL_WARNINGS])
        self._warning_text = list(FATAL_WARNINGS.values())

    def check(self, t: float, force: float) -> None:
        plant = self._plant
        raised = plant.data.warning.number[self._warning_index]
        if raised.any():
            text = self._warning_text[int(np.flatnonzero(raised)[0])]
            raise RunFault(f"MuJoCo warning: {text} at t={t:.3f} s")
        excess = plant.joint_limit_excess()
        if excess.max() > self._margin:
            j = int(np.argmax(excess))
            raise RunFault(f"joint {j + 1} is {excess[j]:.3f} rad beyond its range at t={t:.3f} s")
        if plant.plate_at_upper_stop(self._stop_margin):
            raise RunFault(plate_stop_text(plant.plate_travel(), self._stop_margin, t))
        if self._max_loss > 0 and t >= self._grace:
            self._lost_ticks = self._lost_ticks + 1 if force <= 0.0 else 0
            if self._lost_ticks > self._max_lost_ticks:
                raise RunFault(f"contact lost for more than {self._max_loss:g} s at t={t:.3f} s")
