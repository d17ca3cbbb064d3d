"""Controllers from outside the package: the `puma_contact.controllers` entry point group,
and classes handed to the Python API (`puma_contact.run(controller=MyClass)`).

A plugin is a class with the interface of `control.base.HybridController`: built with
the resolved settings; `reset()`, `compute(meas, ref) -> torque` (N m, 3), `advance(applied)`,
`internals()` and `internal_groups` (label, size) in the order of `internals()`. The loop
runs such classes on its Python path.
"""

from __future__ import annotations

from puma_contact.interfaces import ControllerKind, names

ENTRY_POINT_GROUP = "puma_contact.controllers"
BUILT_IN = names(ControllerKind)

_registered: dict[str, type] = {}


def register_controller(cls: type, name: str | None = None) -> str:
    """Make a controller class known by name in this process (and in the processes it forks)."""
    name = name or getattr(cls, "name", None) or cls.__name__.lower()
    if name in BUILT_IN:
        raise ValueError(f"controller name {name!r} is taken by a built-in controller")
    _registered[name] = cls
    return name


def _entry_points() -> dict:
    from importlib.metadata import entry_points  # 30 ms: not at the command line's start

    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def controller_names() -> tuple[str, ...]:
    """Every controller a run may name: the built-in ones, then the plugins."""
    plugins = sorted((set(_registered) | set(_entry_points())) - set(BUILT_IN))
    return BUILT_IN + tuple(plugins)


def find_controller(name: str) -> type:
    """The class of a plugin controller: a registered one first, then an entry point."""
    if name in _registered:
        return _registered[name]
    found = _entry_points().get(name)
    if found is None:
        raise KeyError(f"no controller named {name!r} (built in: {', '.join(BUILT_IN)})")
    return found.load()
