"""The sliding-mode baseline (62) with the fixed-gain PI force loop."""

from __future__ import annotations

import numpy as np

from puma_contact.settings import Settings
from puma_contact.tasks.tasks import Reference
from reference.controllers.base import HybridController
from reference.plant import Measurement


def sliding_surface(x1_err: np.ndarray, x1_err_rate: np.ndarray, ks1: np.ndarray) -> np.ndarray:
    """s = x1~' + ks1 x1~, paper (62)."""
    return x1_err_rate + ks1 * x1_err


class SMCController(HybridController):
    """tau = M0 (x_d'' - ks1 x1~') + C0 (x2 - s) + G0 - ks2 sgn(s), (62) read with ks1 (D5)."""

    name = "smc"
    internal_groups = HybridController.internal_groups + (("s", 3),)

    def __init__(self, settings: Settings) -> None:
        super().__init__(settings)
        self.ks1, self.ks2 = np.array(settings["smc"]["ks1"]), np.array(settings["smc"]["ks2"])
        self.s = np.zeros(3)

    def position_law(self, meas: Measurement, ref: Reference) -> np.ndarray:
        nom = self.nominal
        self.s = sliding_surface(self.x1_err, self.x1_err_rate, self.ks1)
        return (
            nom.M @ (ref.qdd - self.ks1 * self.x1_err_rate)
            + nom.coriolis(meas.qd - self.s)
            + nom.G
            - self.ks2 * np.sign(self.s)
        )

    def internals(self) -> np.ndarray:
        return np.concatenate([super().internals(), self.s])
