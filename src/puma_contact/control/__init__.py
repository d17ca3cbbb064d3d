"""Controllers: each sees a Measurement, a Reference and its own nominal model, nothing else."""

from __future__ import annotations

from puma_contact.control.base import CompiledController, HybridController
from puma_contact.control.kinds import KINDS
from puma_contact.control.plugin_compiled import CompiledPlugin
from puma_contact.settings import ControlSettings, Settings, SettingsError, control_settings

CONTROLLERS: dict[str, type[CompiledController]] = {k.name: k.cls for k in KINDS}


def one_line(exc: BaseException) -> str:
    """'Type: first line of the message', for an error a plugin raised."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def make_controller(settings: Settings, config: ControlSettings | None = None) -> HybridController:
    """The run's controller. A compiled one (built in, or a compiled plugin) gets its section
    of the settings (`config`, the run's if given, else built from `settings`); one written
    in Python, such as a plugin (an entry point or a class given to the Python API), gets
    the whole resolved settings."""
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
    if issubclass(cls, CompiledController) and not issubclass(cls, CompiledPlugin):
        return cls(config or control_settings(settings))
    try:
        if issubclass(cls, CompiledPlugin):
            return cls(config or control_settings(settings))
        return cls(settings)
    except SettingsError as exc:  # a compiled plugin's function that does not compile
        raise SettingsError(f"controller {name}: {exc}") from None
    except Exception as exc:  # a plugin whose constructor raises: one line, exit 2
        raise SettingsError(f"controller {name}: cannot be built ({one_line(exc)})") from None
