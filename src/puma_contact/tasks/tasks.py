"""Desired trajectories (EXPERIMENT.md section 5), with analytic derivatives.

The loop asks for a block of instants at a time (`reference_block`), so the trajectories are
numpy expressions over arrays of times; the TCP path comes from the planar geometry of the
arm (read from the MJCF), which equals MuJoCo's forward kinematics to rounding.

`plate_sweep` keeps the TCP on the plate at z_c = x_e + lambda_d / k_e while the waist turns
and the reach changes; `paper_joint` is the paper's joint trajectory (64).
The arm's lengths are read from the MJCF, not repeated here.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np

from puma_contact.robot.model import N_JOINTS, load_robot_model
from puma_contact.settings import Settings, SettingsError, WallSettings


class Reference(NamedTuple):
    """The desired state at one instant: joints, their rates, the TCP, the force (a named
    tuple, cheap to build once per tick)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tcp: np.ndarray
    force: float


class ReferenceBlock(NamedTuple):
    """The desired states at n instants: (n, 3) arrays and the (n,) desired force."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tcp: np.ndarray
    force: np.ndarray

    def at(self, i: int) -> Reference:
        return Reference(self.q[i], self.qd[i], self.qdd[i], self.tcp[i], float(self.force[i]))


@dataclass(frozen=True)
class ArmGeometry:
    """Planar arm at q1 = 0 in the world x-z plane: shoulder height, lengths, lateral offset.

    The methods take scalars or arrays of the same shape (numpy broadcasting).
    """

    shoulder_z: float  # d1
    upper: float  # a2
    elbow_x: float  # a3
    lateral: float  # d3 (TCP at world y = -d3 when q1 = 0)
    forearm: float  # d4 + probe length, along the flange z axis

    @classmethod
    def from_model(cls, m: mujoco.MjModel) -> ArmGeometry:
        link4 = m.body("link4").pos
        return cls(
            shoulder_z=float(m.body("link2").pos[2]),
            upper=float(m.body("link3").pos[0]),
            elbow_x=float(link4[0]),
            lateral=float(link4[2]),
            forearm=float(m.body("link5").pos[2] + m.site("tcp").pos[2]),
        )

    @functools.cached_property
    def reach(self) -> float:
        """Length from the elbow to the TCP."""
        return float(np.hypot(self.elbow_x, self.forearm))

    @functools.cached_property
    def beta(self) -> float:
        """Angle of the elbow-TCP line from the forearm's x axis."""
        return float(np.arctan2(self.forearm, self.elbow_x))

    def forward(self, q2, q3):
        """TCP (x, z) of the planar arm."""
        phi = q2 + q3
        x = self.upper * np.cos(q2) + self.elbow_x * np.cos(phi) - self.forearm * np.sin(phi)
        z = self.shoulder_z + self.upper * np.sin(q2) + self.elbow_x * np.sin(phi) + self.forearm * np.cos(phi)
        return x, z

    def world(self, q1, x, z):
        """World TCP position(s) (n, 3) of the planar point (x, z) turned by the waist q1."""
        c, s = np.cos(q1), np.sin(q1)
        y = -self.lateral
        return np.stack(np.broadcast_arrays(c * x - s * y, s * x + c * y, z), axis=-1)

    def inverse(self, x, z, branch: float = 1.0):
        """(q2, q3) reaching (x, z): branch +1 is elbow up (the branch through q = 0), -1 the
        other one (upper arm raised, forearm reaching down)."""
        reach = self.reach
        rx, rz = x, z - self.shoulder_z
        cos_elbow = (rx * rx + rz * rz - self.upper**2 - reach**2) / (2.0 * self.upper * reach)
        if np.any(np.abs(cos_elbow) > 1.0):
            bad = np.flatnonzero(np.abs(np.atleast_1d(cos_elbow)) > 1.0)[0]
            shape = np.shape(cos_elbow)
            bx = float(np.atleast_1d(np.broadcast_to(x, shape))[bad])
            bz = float(np.atleast_1d(np.broadcast_to(z, shape))[bad])
            raise SettingsError(f"the TCP cannot reach x={bx:.4f} m, z={bz:.4f} m (wall.x_e or task)")
        elbow = branch * np.arccos(cos_elbow)
        q3 = elbow - self.beta
        q2 = np.arctan2(rz, rx) - np.arctan2(reach * np.sin(elbow), self.upper + reach * np.cos(elbow))
        return q2, q3

    def rates(self, q2, q3, xd, zd, xdd, zdd):
        """Joint rates ((q2', q3'), (q2'', q3'')) for a TCP moving with (x', z'), (x'', z'')."""
        reach = self.reach
        # p = a2 u(p1) + R u(p2), u(p) = (cos p, sin p), p1 = q2, p2 = q2 + q3 + beta.
        p1, p2 = q2, q2 + q3 + self.beta
        c1, s1, c2, s2 = np.cos(p1), np.sin(p1), np.cos(p2), np.sin(p2)
        j00, j01, j10, j11 = -self.upper * s1, -reach * s2, self.upper * c1, reach * c2
        det = j00 * j11 - j01 * j10
        w1 = (xd * j11 - j01 * zd) / det
        w2 = (j00 * zd - j10 * xd) / det
        bx = xdd + self.upper * w1**2 * c1 + reach * w2**2 * c2
        bz = zdd + self.upper * w1**2 * s1 + reach * w2**2 * s2
        a1 = (bx * j11 - j01 * bz) / det
        a2 = (j00 * bz - j10 * bx) / det
        return (w1, w2 - w1), (a1, a2 - a1)


class Task:
    """A desired trajectory: `reference_block(t)` for many instants, `reference(t)` for one."""

    cartesian: bool
    force: float

    def __init__(self, settings: Settings) -> None:
        raise NotImplementedError

    def initial_q(self) -> np.ndarray:
        raise NotImplementedError

    def reference_block(self, t: np.ndarray) -> ReferenceBlock:
        raise NotImplementedError

    def reference(self, t: float) -> Reference:
        """The desired state at time t (the same numbers as `reference_block`)."""
        return self.reference_block(np.array([float(t)])).at(0)


class PlateSweep(Task):
    """Press the wall with lambda_d while the TCP sweeps along it (EXPERIMENT.md section 5).

    With the wall above (default) the TCP works at z_c = x_e + lambda_d / k_e, pressing up,
    elbow up. With a table below (wall.side = below) it works at z_c = x_e - lambda_d / k_e,
    pressing down, on the other elbow branch: elbow up would put joint 2 at -51..-64 deg,
    beyond its -45 deg stop, while the raised upper arm (q2 near 90 deg) stays in range.
    """

    cartesian = True

    def __init__(self, settings: Settings) -> None:
        p = settings["plate_sweep"]
        self._A, self._w = p["waist_amplitude"], p["waist_frequency"]
        self._c, self._a, self._wr = p["reach_center"], p["reach_amplitude"], p["reach_frequency"]
        self.force = settings["lambda_d"]
        self.x_e = settings["wall"]["x_e"]
        self.into = WallSettings.of(settings["wall"]).into  # also the elbow branch: +1 up, -1 the other
        self.height = self.x_e + self.into * self.force / settings["k_e_nominal"]
        self.arm = ArmGeometry.from_model(load_robot_model())
        for reach in (self._c - self._a, self._c + self._a):
            self.arm.inverse(reach, self.height, self.into)
            self.arm.inverse(reach, self.x_e, self.into)

    @property
    def min_reach(self) -> float:
        return self._c - self._a

    @property
    def max_reach(self) -> float:
        return self._c + self._a

    def initial_q(self) -> np.ndarray:
        """At x_arm(0), the TCP on the undeflected wall, q1 = q1_d(0)."""
        q2, q3 = self.arm.inverse(self._c, self.x_e, self.into)
        return np.array([0.0, float(q2), float(q3)])

    def reference_block(self, t: np.ndarray) -> ReferenceBlock:
        t = np.asarray(t, dtype=float)
        w, wr = self._w, self._wr
        sw, cw = np.sin(w * t), np.cos(w * t)
        q1, q1d, q1dd = self._A * sw, self._A * w * cw, -self._A * w * w * sw
        sr, cr = np.sin(wr * t), np.cos(wr * t)
        x, xd, xdd = self._c + self._a * sr, self._a * wr * cr, -self._a * wr * wr * sr
        q2, q3 = self.arm.inverse(x, self.height, self.into)
        (q2d, q3d), (q2dd, q3dd) = self.arm.rates(q2, q3, xd, 0.0, xdd, 0.0)
        return ReferenceBlock(
            np.stack([q1, q2, q3], axis=-1),
            np.stack([q1d, q2d, q3d], axis=-1),
            np.stack([q1dd, q2dd, q3dd], axis=-1),
            self.arm.world(q1, x, self.height),
            np.full(t.shape, self.force),
        )


class PaperJoint(Task):
    """The paper's joint trajectory (64): q_d = A [sin w1 t, sin w2 t, sin w3 t], from q = 0."""

    cartesian = False

    def __init__(self, settings: Settings) -> None:
        p = settings["paper_joint"]
        self._A, self._w = p["amplitude"], np.array(p["frequencies"])
        self.force = settings["lambda_d"]
        self.arm = ArmGeometry.from_model(load_robot_model())

    def initial_q(self) -> np.ndarray:
        return np.zeros(N_JOINTS)

    def reference_block(self, t: np.ndarray) -> ReferenceBlock:
        A, w = self._A, self._w
        wt = np.multiply.outer(np.asarray(t, dtype=float), w)
        q = A * np.sin(wt)
        x, z = self.arm.forward(q[:, 1], q[:, 2])
        return ReferenceBlock(
            q,
            A * w * np.cos(wt),
            -A * w * w * np.sin(wt),
            self.arm.world(q[:, 0], x, z),
            np.full(q.shape[0], self.force),
        )


def static_holding_torque(task: PlateSweep, nominal, reach: float) -> np.ndarray:
    """Joint torque that holds the arm still at `reach` on the path pressing lambda_d:
    G(q) - J^T f_wall with the wall's reaction f_wall = (0, 0, -+lambda_d) (out of the wall),
    from the unscaled model (a property of the task, not of a controller)."""
    q2, q3 = task.arm.inverse(reach, task.height, task.into)
    nominal.update(np.array([0.0, float(q2), float(q3)]), np.zeros(N_JOINTS))
    return nominal.G + task.into * task.force * nominal.jac[2]


def desired_path(task: Task, duration: float, step: float = 0.05) -> np.ndarray:
    """The desired TCP position every `step` seconds of a run, (n, 3) (the viewers draw it)."""
    return task.reference_block(np.arange(0.0, duration, step)).tcp


TASKS: dict[str, type[Task]] = {"plate_sweep": PlateSweep, "paper_joint": PaperJoint}


def make_task(settings: Settings) -> Task:
    return TASKS[settings["task"]](settings)
