"""A wall of exact stiffness k in N/m for any MuJoCo model (docs/compliant-contact.md).

MuJoCo's `solref` stiffness is an acceleration per metre, not N/m. Here the compliance is a
plate body on a slide joint along the wall's inward normal, with the joint's `stiffness` = k
(N/m) and `springref` 0; the probe touches the plate through an ordinary stiff contact, so
the contact force at rest is k times the plate's deflection. `compliant_wall` writes the MJCF
as text: no MuJoCo is needed to produce it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from numbers import Real

CONTACT_TIMECONST = 0.004  # s: solref of the stiff probe contact and of the rest stop


class WallError(ValueError):
    """A parameter of `compliant_wall` is not allowed; `parameter` names it."""

    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(f"{parameter}: {message}")
        self.parameter = parameter


def _num(x: float) -> str:
    """Shortest text that reads back as exactly x."""
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


def _vec(values: Sequence[float]) -> str:
    return " ".join(_num(v) for v in values)


def _positive(parameter: str, value: float) -> float:
    if not (isinstance(value, Real) and math.isfinite(value) and value > 0):
        raise WallError(parameter, f"{value!r} is not allowed: a finite number > 0")
    return float(value)


def _triple(parameter: str, value: object) -> tuple[float, float, float]:
    try:
        values: tuple = tuple(value) if not isinstance(value, str) else ()  # type: ignore[arg-type]
    except TypeError:
        values = (value,)
    if len(values) != 3 or not all(isinstance(v, Real) and math.isfinite(v) for v in values):
        raise WallError(parameter, f"{value!r} is not allowed: three finite numbers x, y, z")
    return float(values[0]), float(values[1]), float(values[2])


def _name(parameter: str, value: str) -> str:
    if not isinstance(value, str) or not value or any(c in value for c in "<>&\"' \t\n"):
        raise WallError(parameter, f"{value!r} is not allowed: a non-empty name without spaces, quotes, <, > or &")
    return value


def plate_damping(k: float, mass: float, damping: float | None, damping_ratio: float | None) -> float:
    """The plate's damping c in N s/m: `damping` itself, or damping_ratio * 2 sqrt(k mass)."""
    if (damping is None) == (damping_ratio is None):
        raise WallError("damping", "give exactly one of damping (N s/m) and damping_ratio")
    value = damping if damping is not None else damping_ratio
    parameter = "damping" if damping is not None else "damping_ratio"
    if not (isinstance(value, Real) and math.isfinite(value) and value >= 0):
        raise WallError(parameter, f"{value!r} is not allowed: a finite number >= 0")
    return float(value) if damping is not None else float(value) * 2.0 * math.sqrt(k * mass)


def compliant_wall(
    k: float,
    damping: float | None = None,
    damping_ratio: float | None = None,
    mass: float = 0.2,
    travel: float = 0.5,
    one_sided: bool = True,
    normal: Sequence[float] = (0.0, 0.0, -1.0),
    at: float | Sequence[float] = (0.0, 0.0, 0.0),
    size: Sequence[float] = (0.5, 0.5, 0.005),
    name: str = "wall",
    probe_geom: str | None = None,
    timeconst: float = CONTACT_TIMECONST,
) -> str:
    """MJCF for a wall whose contact force is k * deflection at rest, as a `<mujoco>` file
    to `<include>` at the top level of a model (or to paste its sections into one).

    k: the wall's stiffness, N/m (> 0).
    damping: the plate's damping, N s/m (>= 0); or damping_ratio (>= 0), c = ratio * 2 sqrt(k mass).
        Give exactly one of the two.
    mass: the plate's mass, kg (> 0). It is inertia the probe has to push: small is closer
        to a massless spring; k / mass sets the plate's frequency, which the time step must resolve.
    travel: how far the plate can be pushed in, m (> 0).
    one_sided: the plate rests on a stop at its rest position, so it moves into the wall
        only (range [0, travel]); False: range [-travel, travel], it oscillates freely about rest.
    normal: the face's outward normal, the direction of the force on the probe (any non-zero
        vector; normalised). The plate's slide joint is along -normal.
    at: the centre of the face at rest, m, three numbers; one number h means (0, 0, h).
    size: the plate's half sizes (the face's two half widths, the half thickness), m (> 0).
    name: the plate's body and geom; its joint is `<name>_z` (the plate's local z, into
        the wall), the pair `probe_<name>`, the sensor `<name>_contacts`.
    probe_geom: the geom that touches the wall. Given, the file also holds the contact pair
        (frictionless, condim 1) and a `contact` sensor (found, force per contact, up to 4), and the
        plate collides through that pair only; None: the plate collides as any geom (contype,
        conaffinity 1) and the force is read with `mj_contactForce`.
    timeconst: the time constant of the stiff probe contact and of the rest stop, s (> 0;
        MuJoCo uses at least twice the time step).

    The deflection is the joint's position (m); the plate's gravity is compensated.
    """
    k = _positive("k", k)
    mass = _positive("mass", mass)
    travel = _positive("travel", travel)
    timeconst = _positive("timeconst", timeconst)
    c = plate_damping(k, mass, damping, damping_ratio)
    n = _triple("normal", normal)
    length = math.sqrt(sum(v * v for v in n))
    if length == 0.0:
        raise WallError("normal", f"{normal!r} is not allowed: a non-zero vector")
    inward = tuple(0.0 - v / length for v in n)  # 0.0 -: no negative zeros in the text
    centre = _triple("at", (0.0, 0.0, at) if isinstance(at, Real) else at)
    half = _triple("size", size)
    for v in half:
        _positive("size", v)
    name = _name("name", name)
    a, b, t = half
    inertia = (mass * (b * b + t * t) / 3.0, mass * (a * a + t * t) / 3.0, mass * (a * a + b * b) / 3.0)
    low = 0.0 if one_sided else -travel
    solref = f"{_num(timeconst)} 1"
    # With a probe the pair (and its solref) is the plate's only contact.
    collide = 'contype="0" conaffinity="0"' if probe_geom else f'contype="1" conaffinity="1" solref="{solref}"'
    lines = [
        f'<mujoco model="{name}">',
        "  <!-- puma_contact.plant.walls.compliant_wall: contact force = k * deflection at rest, "
        f"k = {_num(k)} N/m, c = {_num(c)} N s/m -->",
        "  <worldbody>",
        f'    <body name="{name}" pos="{_vec(centre)}" zaxis="{_vec(inward)}" gravcomp="1">',
        f'      <joint name="{name}_z" type="slide" axis="0 0 1" stiffness="{_num(k)}" springref="0" '
        f'damping="{_num(c)}" range="{_num(low)} {_num(travel)}" limited="true" solreflimit="{solref}"/>',
        f'      <inertial pos="0 0 {_num(t)}" mass="{_num(mass)}" diaginertia="{_vec(inertia)}"/>',
        f'      <geom name="{name}" type="box" pos="0 0 {_num(t)}" size="{_vec(half)}" {collide} '
        'rgba="0.2 0.5 0.9 0.4"/>',
        "    </body>",
        "  </worldbody>",
    ]
    if probe_geom:
        probe = _name("probe_geom", probe_geom)
        lines += [
            "  <contact>",
            f'    <pair name="probe_{name}" geom1="{probe}" geom2="{name}" condim="1" solref="{solref}"/>',
            "  </contact>",
            "  <sensor>",
            f'    <contact name="{name}_contacts" geom1="{probe}" geom2="{name}" num="4" data="found force" '
            'reduce="none"/>',
            "  </sensor>",
        ]
    return "\n".join([*lines, "</mujoco>", ""])
