"""Controllers: each sees a Measurement, a Reference and its own nominal model, nothing else."""

from __future__ import annotations

from puma_contact.control.base import CompiledController, HybridController
from puma_contact.control.kinds import KINDS
from puma_contact.settings import Settings, control_settings

CONTROLLERS: dict[str, type[HybridController]] = {k.name: k.cls for k in KINDS}


def make_controller(settings: Settings) -> HybridController:
    """The run's controller. A compiled (built-in) one gets its section of the settings; one
    written in Python, such as a plugin (an entry point or a class given to the Python API),
    gets the whole resolved settings."""
    name = settings["controller"]
    if name in CONTROLLERS:
        cls: type[HybridController] = CONTROLLERS[name]
    else:
        from puma_contact.plugins import find_controller

        cls = find_controller(name)
    if issubclass(cls, CompiledController):
        return cls(control_settings(settings))
    return cls(settings)
