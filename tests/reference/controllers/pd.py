"""The PD baseline (61) with the fixed-gain PI force loop."""

from __future__ import annotations

import numpy as np

from puma_contact.settings import Settings
from puma_contact.tasks.tasks import Reference
from reference.controllers.base import HybridController
from reference.plant import Measurement


def pd_law(x1_err: np.ndarray, x1_err_rate: np.ndarray, kp: float, kd: float) -> np.ndarray:
    """tau = -kp x1~ - kd x1~' (61); no gravity compensation, as printed."""
    return -kp * x1_err - kd * x1_err_rate


class PDController(HybridController):
    name = "pd"

    def __init__(self, settings: Settings) -> None:
        super().__init__(settings)
        self.kp, self.kd = settings["pd"]["kp"], settings["pd"]["kd"]

    def position_law(self, meas: Measurement, ref: Reference) -> np.ndarray:
        return pd_law(self.x1_err, self.x1_err_rate, self.kp, self.kd)
