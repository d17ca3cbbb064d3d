"""Controllers: each sees a Measurement, a Reference and its own nominal model, nothing else."""

from __future__ import annotations

from puma_contact.settings import Settings
from reference.controllers.arhfpc import ARHFPC
from reference.controllers.backstepping import BacksteppingController
from reference.controllers.base import HybridController
from reference.controllers.pd import PDController
from reference.controllers.smc import SMCController

CONTROLLERS: dict[str, type[HybridController]] = {
    "arhfpc": ARHFPC,
    "pd": PDController,
    "smc": SMCController,
    "backstepping": BacksteppingController,
}


def make_controller(settings: Settings) -> HybridController:
    return CONTROLLERS[settings["controller"]](settings)
