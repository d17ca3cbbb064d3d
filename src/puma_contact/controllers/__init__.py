"""Controllers: each sees a Measurement, a Reference and its own nominal model, nothing else."""

from __future__ import annotations

from puma_contact.controllers.arhfpc import ARHFPC
from puma_contact.controllers.backstepping import BacksteppingController
from puma_contact.controllers.base import HybridController
from puma_contact.controllers.pd import PDController
from puma_contact.controllers.smc import SMCController
from puma_contact.settings import Settings

CONTROLLERS: dict[str, type[HybridController]] = {
    "arhfpc": ARHFPC,
    "pd": PDController,
    "smc": SMCController,
    "backstepping": BacksteppingController,
}


def make_controller(settings: Settings) -> HybridController:
    name = settings["controller"]
    if name not in CONTROLLERS:  # a plugin: entry point or a class given to the Python API
        from puma_contact.plugins import find_controller

        return find_controller(name)(settings)
    return CONTROLLERS[name](settings)
