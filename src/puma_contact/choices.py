"""The settings' named choices that the compiled code reads as numbers: each choice's names
and codes, declared once.

`settings.CHOICES` takes the names from here (`names`); the compiled code compares the
codes (numba reads an `IntEnum` member as an integer constant). They sit below `settings`
and `plugins`, which import them, and below `control`, whose table of kinds
(control/kinds.py) gives each `ControllerKind` its class, internals, parameters and gains.
"""

from __future__ import annotations

from enum import IntEnum


class ControllerKind(IntEnum):
    """The built-in (compiled) controllers; each has one row in control/kinds.py."""

    arhfpc = 0
    pd = 1
    smc = 2
    backstepping = 3


class Observer(IntEnum):
    """`arhfpc.observer`: (31) as printed, or the standard nonlinear observer (D2)."""

    mdo = 0
    standard = 1


class Hybrid(IntEnum):
    """`hybrid`: the position loop sees no error along the wall's normal, or the whole (D1)."""

    projected = 0
    literal = 1


class AntiWindup(IntEnum):
    """`force_pi.anti_windup`: of the force integral (D21)."""

    none = 0
    clamp = 1
    conditional = 2


class Nominal(IntEnum):
    """`nominal`: how the nominal model computes M0, C0, G0, the TCP and J: MuJoCo's passes, or
    the closed form of robot/closed_form.py (equal to rounding, in fewer operations)."""

    rne = 0
    closed_form = 1


class Saturation(IntEnum):
    """`saturation`: each joint clipped to its limit, or the torque vector scaled (D23)."""

    per_joint = 0
    scaled = 1


def names(choice: type[IntEnum]) -> tuple[str, ...]:
    """The names a setting of this choice allows, in code order."""
    return tuple(member.name for member in choice)
