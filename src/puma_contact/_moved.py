"""The module names of release 0.1 before the subpackages, importable for one more release.

`import puma_contact.loop` still works and gives `puma_contact.experiment.loop` itself (the
same module object), with a DeprecationWarning that names the new place. Remove in 0.3.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import types
import warnings

MOVED = {
    "puma_contact.model": "puma_contact.robot.model",
    "puma_contact.geometry": "puma_contact.robot.geometry",
    "puma_contact.resources": "puma_contact.robot.resources",
    "puma_contact.mjc": "puma_contact.robot.mjc",
    "puma_contact.plant": "puma_contact.plant.plant",
    "puma_contact.disturbances": "puma_contact.plant.disturbances",
    "puma_contact.tasks": "puma_contact.tasks.tasks",
    "puma_contact.controllers": "puma_contact.control",
    "puma_contact.controllers.base": "puma_contact.control.base",
    "puma_contact.controllers.compiled": "puma_contact.control.compiled",
    "puma_contact.controllers.state": "puma_contact.control.state",
    "puma_contact.controllers.arhfpc": "puma_contact.control.arhfpc",
    "puma_contact.controllers.pd": "puma_contact.control.pd",
    "puma_contact.controllers.smc": "puma_contact.control.smc",
    "puma_contact.controllers.backstepping": "puma_contact.control.backstepping",
    "puma_contact.filters": "puma_contact.control.parts.filters",
    "puma_contact.rbf": "puma_contact.control.parts.rbf",
    "puma_contact.observers": "puma_contact.control.parts.observers",
    "puma_contact.force": "puma_contact.control.parts.force",
    "puma_contact.hybrid": "puma_contact.control.parts.hybrid",
    "puma_contact.saturation": "puma_contact.control.parts.saturation",
    "puma_contact.linalg": "puma_contact.control.parts.linalg",
    "puma_contact.mcap_writer": "puma_contact.recording.mcap_writer",
    "puma_contact.protobuf_schema": "puma_contact.recording.protobuf_schema",
    "puma_contact.foxglove": "puma_contact.recording.foxglove",
    "puma_contact.rerun_log": "puma_contact.recording.rerun_log",
    "puma_contact.readback": "puma_contact.recording.readback",
    "puma_contact.replay": "puma_contact.recording.replay",
    "puma_contact.recording": "puma_contact.recording.recorder",
    "puma_contact.signals": "puma_contact.recording.signals",
    "puma_contact.targets": "puma_contact.recording.targets",
    "puma_contact.outputs": "puma_contact.recording.outputs",
    "puma_contact.loop": "puma_contact.experiment.loop",
    "puma_contact.runner": "puma_contact.experiment.runner",
    "puma_contact.metrics": "puma_contact.experiment.metrics",
    "puma_contact.faults": "puma_contact.experiment.faults",
    "puma_contact.summary": "puma_contact.experiment.summary",
    "puma_contact.sinks": "puma_contact.experiment.sinks",
    "puma_contact.grid": "puma_contact.grid.backends",
    "puma_contact.compare": "puma_contact.grid.compare",
    "puma_contact.figures": "puma_contact.grid.figures",
    "puma_contact.smoke": "puma_contact.grid.smoke",
    "puma_contact.feasibility": "puma_contact.grid.feasibility",
}


class _MovedModules(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def find_spec(self, fullname: str, path: object, target: object = None) -> importlib.machinery.ModuleSpec | None:
        return importlib.util.spec_from_loader(fullname, self) if fullname in MOVED else None

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> types.ModuleType:
        new = MOVED[spec.name]
        warnings.warn(
            f"{spec.name} moved to {new}; the old name goes away in release 0.3", DeprecationWarning, stacklevel=2
        )
        return importlib.import_module(new)

    def exec_module(self, module: types.ModuleType) -> None:
        pass  # the new module is already executed


def install() -> None:
    if not any(isinstance(finder, _MovedModules) for finder in sys.meta_path):
        sys.meta_path.append(_MovedModules())
