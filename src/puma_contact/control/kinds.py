"""The built-in controller kinds, one row each, made from `interfaces.KIND_TABLE` and each
kind's module: everything the package needs to run a kind.

A row holds its `interfaces.ControllerKind` (the name a run's `controller` setting gives and
the id the compiled tick branches on), its internals (label, size) in record order (its
module's `INTERNALS`, else `SHARED_INTERNALS`) and its params builder (the module's
`params`: its own fields of `ControllerParams`). Its `CompiledController` subclass is made
from the row. `control.CONTROLLERS` takes the classes from here; a test checks that every
kind has exactly one row, in id order.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from puma_contact.control.base import CompiledController
from puma_contact.control.compiled import MODULES
from puma_contact.control.state import SHARED_INTERNALS
from puma_contact.interfaces import KIND_TABLE, ControllerKind
from puma_contact.settings import ControlSettings


@dataclass(frozen=True)
class Kind:
    """One built-in controller kind; `cls` is made from the other fields."""

    kind: ControllerKind
    doc: str
    internals: tuple[tuple[str, int], ...]
    params: Callable[[ControlSettings], dict[str, Any]]
    model_free: bool  # interfaces.KindSpec.model_free
    cls: type[CompiledController] = field(init=False, repr=False, compare=False)

    @property
    def name(self) -> str:
        return self.kind.name

    def __post_init__(self) -> None:
        attrs = {
            "__doc__": self.doc,
            "__module__": __name__,
            "name": self.name,
            "kind": int(self.kind),
            "internal_groups": self.internals,
            "own_params": staticmethod(self.params),
        }
        object.__setattr__(self, "cls", type(f"{self.name.title()}Controller", (CompiledController,), attrs))


KINDS: tuple[Kind, ...] = tuple(
    Kind(
        ControllerKind(i),
        f"{(module.__doc__ or '').splitlines()[0]} ({module.__name__.split('.', 1)[1].replace('.', '/')}.py)",
        getattr(module, "INTERNALS", SHARED_INTERNALS),
        module.params,
        spec.model_free,
    )
    for i, (spec, module) in enumerate(zip(KIND_TABLE, MODULES, strict=True))
)
