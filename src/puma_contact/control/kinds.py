"""The built-in controller kinds, one row each: everything the package needs to run a kind.

A row names its `interfaces.ControllerKind` (the name a run's `controller` setting gives and
the id the compiled tick branches on), its internals (label, size) in record order and its
params builder (its own fields of `ControllerParams`); the gains `tune` varies are declared
in experiments/search_space.toml. Its `CompiledController` subclass is made from the row.
`settings.CHOICES["controller"]` and `plugins.BUILT_IN` take the names from `ControllerKind`,
`control.CONTROLLERS` the classes from here; a test checks that every kind has exactly one row, in id order.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from puma_contact.control import arhfpc, backstepping, pd, smc
from puma_contact.control.base import CompiledController
from puma_contact.control.state import SHARED_INTERNALS
from puma_contact.interfaces import ControllerKind
from puma_contact.settings import ControlSettings


@dataclass(frozen=True)
class Kind:
    """One built-in controller kind; `cls` is made from the other fields."""

    kind: ControllerKind
    doc: str
    internals: tuple[tuple[str, int], ...]
    params: Callable[[ControlSettings], dict[str, Any]]
    # Its law reads no nominal dynamics (M0, C0, G0): the model error (7) of scenario 3 cannot reach it.
    model_free: bool = False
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


KINDS: tuple[Kind, ...] = (
    Kind(
        ControllerKind.arhfpc,
        "The paper's adaptive robust hybrid force/position controller (control/arhfpc.py).",
        arhfpc.INTERNALS,
        arhfpc.params,
    ),
    Kind(
        ControllerKind.pd,
        "The PD baseline (61) (control/pd.py).",
        SHARED_INTERNALS,
        pd.params,
        model_free=True,  # (61): -kp x1~ - kd x1~', no gravity compensation
    ),
    Kind(
        ControllerKind.smc,
        "The sliding-mode baseline (62) (control/smc.py).",
        smc.INTERNALS,
        smc.params,
    ),
    Kind(
        ControllerKind.backstepping,
        "The backstepping baseline (63) (control/backstepping.py).",
        SHARED_INTERNALS,
        backstepping.params,
    ),
)
