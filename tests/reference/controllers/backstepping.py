"""The backstepping baseline (63) with the fixed-gain PI force loop."""

from __future__ import annotations

import numpy as np

from puma_contact.settings import Settings
from puma_contact.tasks.tasks import Reference
from reference.controllers.base import HybridController
from reference.plant import Measurement


class BacksteppingController(HybridController):
    """tau = M x_d'' + (C - kb2 - M kb1) x2 + G - (kb1 kb2 + I) x1~ + (M kb1 + kb2) x_d', (63).

    M, C, G from the nominal model; x2 is the measured joint rate, as printed.
    """

    name = "backstepping"

    def __init__(self, settings: Settings) -> None:
        super().__init__(settings)
        self.kb1 = np.array(settings["backstepping"]["kb1"])
        self.kb2 = np.array(settings["backstepping"]["kb2"])

    def position_law(self, meas: Measurement, ref: Reference) -> np.ndarray:
        nom, kb1, kb2 = self.nominal, self.kb1, self.kb2
        x2, qd_d = meas.qd, ref.qd
        return (
            nom.M @ ref.qdd
            + nom.coriolis_qd()
            - kb2 * x2
            - nom.M @ (kb1 * x2)
            + nom.G
            - (kb1 * kb2 + 1.0) * self.x1_err
            + nom.M @ (kb1 * qd_d)
            + kb2 * qd_d
        )
