"""Controllers: each sees a Measurement, a Reference and its own nominal model, nothing else."""

from __future__ import annotations

from puma_contact.control import arhfpc, smc
from puma_contact.control.base import CompiledController, HybridController
from puma_contact.control.state import ARHFPC_KIND, BACKSTEPPING_KIND, PD_KIND, SMC_KIND
from puma_contact.settings import Settings, SettingsError, control_settings


class ARHFPC(CompiledController):
    """The paper's adaptive robust hybrid force/position controller (control/arhfpc.py)."""

    name, kind = "arhfpc", ARHFPC_KIND
    internal_groups = arhfpc.INTERNALS


class PDController(CompiledController):
    """The PD baseline (61) (control/pd.py)."""

    name, kind = "pd", PD_KIND


class SMCController(CompiledController):
    """The sliding-mode baseline (62) (control/smc.py)."""

    name, kind = "smc", SMC_KIND
    internal_groups = HybridController.internal_groups + smc.INTERNALS


class BacksteppingController(CompiledController):
    """The backstepping baseline (63) (control/backstepping.py)."""

    name, kind = "backstepping", BACKSTEPPING_KIND


CONTROLLERS: dict[str, type[HybridController]] = {
    "arhfpc": ARHFPC,
    "pd": PDController,
    "smc": SMCController,
    "backstepping": BacksteppingController,
}


def one_line(exc: BaseException) -> str:
    """'Type: first line of the message', for an error a plugin raised."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def make_controller(settings: Settings) -> HybridController:
    """The run's controller. A compiled (built-in) one gets its section of the settings; one
    written in Python, such as a plugin (an entry point or a class given to the Python API),
    gets the whole resolved settings."""
    name = settings["controller"]
    if name in CONTROLLERS:
        cls: type[HybridController] = CONTROLLERS[name]
    else:
        from puma_contact.plugins import find_controller

        try:
            cls = find_controller(name)
        except KeyError:
            raise
        except Exception as exc:  # a plugin that does not import: one line, exit 2
            raise SettingsError(f"controller {name}: cannot be loaded ({one_line(exc)})") from None
    if issubclass(cls, CompiledController):
        return cls(control_settings(settings))
    try:
        return cls(settings)
    except Exception as exc:  # a plugin whose constructor raises: one line, exit 2
        raise SettingsError(f"controller {name}: cannot be built ({one_line(exc)})") from None
