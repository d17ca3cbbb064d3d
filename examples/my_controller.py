"""Your own controller: a PD with gravity compensation, outside the package.

    tau = -kp x1~ - kd x1~' + G^(q) + J^T S2 lambda_c

It reuses what every built-in controller shares (control/base.py HybridController: the
nominal model, the hybrid position error x1~, the PI force loop lambda_c) and adds the
nominal gravity torque G^(q) to the PD law (61); kp and kd are the PD baseline's settings
(`--set pd.kp=...`). Use it in either of two ways:

- Installed as a plugin (entry point group `puma_contact.controllers`, see pyproject.toml
  beside this file): `pip install ./examples`, then
      puma-contact run --controller gravity_pd --set d_scale=0
      puma-contact compare --controllers gravity_pd,pd --scenarios 1 --duration 10
- From Python, without installing anything: `python examples/my_controller.py`, which runs
  it through `puma_contact.run(controller=GravityPD)`.
"""

from __future__ import annotations

import numpy as np

from puma_contact.control.base import HybridController


class GravityPD(HybridController):
    name = "gravity_pd"  # the name a run is chosen by, and its MCAP topic /controller/gravity_pd
    # The values internals() returns, recorded every tick: the base's, plus the gravity term.
    internal_groups = HybridController.internal_groups + (("gravity", 3),)

    def __init__(self, settings: dict) -> None:
        super().__init__(settings)
        self.kp, self.kd = settings["pd"]["kp"], settings["pd"]["kd"]
        self.gravity = np.zeros(3)

    def position_law(self, meas, ref) -> np.ndarray:
        self.gravity = self.nominal.G.copy()  # compute() has updated the nominal model at meas.q
        return -self.kp * self.x1_err - self.kd * self.x1_err_rate + self.gravity

    def internals(self) -> np.ndarray:
        return np.concatenate([super().internals(), self.gravity])


if __name__ == "__main__":
    import puma_contact

    for cls in (GravityPD, "pd"):
        result = puma_contact.run(controller=cls, d_scale=0.0, duration=5.0)
        print(
            f"{result.settings['controller']:10s} force RMS error {result.metrics['force_rms']:.2f} N, "
            f"I_RSE {result.metrics['i_rse']:.3f}"
        )
