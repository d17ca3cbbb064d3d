"""The robot model as the controller knows it: M0, C0(q, q')v, G0, TCP and its Jacobian.

The nominal model is its own MuJoCo model of the robot alone (no wall), evaluated at the
*measured* state. It never touches the plant's MjData. Scenario 3's uncertainty (7) is a
scaling of the true terms: M0 = (1 - dM) M, C0 = (1 - dC) C, G0 = (1 - dG) G.

The terms are computed by compiled functions (nominal.py's `nominal_update`,
`nominal_coriolis`, ...) that call MuJoCo's C functions on the nominal model's own MjData;
with the setting `nominal = "closed_form"` they evaluate the closed form of
robot/closed_form.py instead. The compiled loop calls them directly, and `NominalModel`
calls the same functions from Python. This module itself imports no numba: `NominalTerms`
gives the unscaled terms at rest through MuJoCo's Python functions, for commands that only
print them (`info`).
"""

from __future__ import annotations

import copy
import functools
from typing import TYPE_CHECKING, NamedTuple

import mujoco
import numpy as np

from puma_contact.interfaces import Nominal
from puma_contact.robot.resources import assets_dir

if TYPE_CHECKING:  # the closed form's module compiles with numba, which `info` never loads
    from puma_contact.robot.closed_form import ClosedForm

N_JOINTS = 3


@functools.cache
def no_log_file() -> None:
    """MuJoCo's warnings go to the console only. Its default also appends them to
    MUJOCO_LOG.TXT in whatever folder the user runs from; a run reports each warning itself,
    as the fault that ends it."""
    config = mujoco.MjLogConfig.get()
    config.logto_file = False
    config.set()


@functools.cache  # compiling the MJCF costs about 3 ms, a copy of the model 0.3 ms
def _compiled(name: str) -> mujoco.MjModel:
    no_log_file()
    return mujoco.MjModel.from_xml_path(str(assets_dir() / name))


def load_robot_model() -> mujoco.MjModel:
    """The PUMA 560 of assets/puma560.xml, without the wall (a copy of its own)."""
    return copy.copy(_compiled("puma560.xml"))


def load_scene_model() -> mujoco.MjModel:
    """The experiment scene of assets/scene.xml: robot, plate wall and their contact pair (a copy of its own)."""
    return copy.copy(_compiled("scene.xml"))


def plate_mass() -> float:
    """The wall plate's mass (assets/scene.xml), kg: its inertia is what may separate the
    contact's force from the plate's spring force."""
    m = _compiled("scene.xml")
    return float(m.body_subtreemass[m.body("plate").id])


class NominalArrays(NamedTuple):
    """The nominal model's MuJoCo pointers, views of its MjData and the computed terms."""

    m: int  # MjModel address
    d: int  # MjData address
    qpos: np.ndarray  # views of the nominal MjData
    qvel: np.ndarray
    site_xpos: np.ndarray
    tcp_site: np.int32
    scales: np.ndarray  # (1 - dM, 1 - dC, 1 - dG)
    full_m: np.ndarray  # (nv, nv) work buffer
    jacp: np.ndarray  # (3, nv) work buffer
    bias: np.ndarray  # (nv,) work buffer
    plus: np.ndarray  # (nv,) work buffer
    qd: np.ndarray  # the measured q' of the last update
    gravity: np.ndarray  # G(q), unscaled
    M: np.ndarray  # M0(q)
    G: np.ndarray  # G0(q)
    tcp: np.ndarray  # TCP position p(q)
    jac: np.ndarray  # translational TCP Jacobian J(q)
    method: int  # a Nominal code: MuJoCo's passes or the closed form
    closed_form: ClosedForm


class NominalModel:
    """Rigid-body terms of joints 1-3 at a given (q, q'), with the uncertainty scaling of (7).

    Call `update(q, qd)` once per control tick, then read `M`, `G`, `tcp`, `jac` and call
    `coriolis(v)` for C0(q, q') v. `motor_inertia=False` removes the armature Jm G^2 from
    the model (EXPERIMENT.md section 11). `method` is a `Nominal` name: MuJoCo's passes
    (the reference) or the closed form.
    """

    def __init__(
        self, dM: float = 0.0, dC: float = 0.0, dG: float = 0.0, motor_inertia: bool = True, method: str = "rne"
    ) -> None:
        self._m = load_robot_model()
        if not motor_inertia:
            self._m.dof_armature[:] = 0.0
        self._d = mujoco.MjData(self._m)
        # numba: only where the compiled terms run
        from puma_contact.robot.closed_form import closed_form_constants
        from puma_contact.robot.mjc import mj_functions

        self.fns = mj_functions()
        nv = self._m.nv
        tcp_site = self._m.site("tcp").id
        self.arrays = NominalArrays(
            self._m._address,
            self._d._address,
            self._d.qpos,
            self._d.qvel,
            self._d.site_xpos,
            np.int32(tcp_site),
            np.array([1.0 - dM, 1.0 - dC, 1.0 - dG]),
            np.zeros((nv, nv)),
            np.zeros((3, nv)),
            np.zeros(nv),
            np.zeros(nv),
            np.zeros(N_JOINTS),
            np.zeros(N_JOINTS),
            np.zeros((N_JOINTS, N_JOINTS)),
            np.zeros(N_JOINTS),
            np.zeros(3),
            np.zeros((3, N_JOINTS)),
            int(Nominal[method]),
            closed_form_constants(self._m, tcp_site),
        )

    @property
    def M(self) -> np.ndarray:
        return self.arrays.M

    @property
    def G(self) -> np.ndarray:
        return self.arrays.G

    @property
    def tcp(self) -> np.ndarray:
        return self.arrays.tcp

    @property
    def jac(self) -> np.ndarray:
        return self.arrays.jac

    def update(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Evaluate M0, G0, the TCP position and its translational Jacobian at (q, q')."""
        from puma_contact.robot.nominal import nominal_update

        nominal_update(self.fns, self.arrays, np.asarray(q, dtype=float), np.asarray(qd, dtype=float))

    def coriolis(self, v: np.ndarray) -> np.ndarray:
        """C0(q, q') v (see `nominal_coriolis`)."""
        from puma_contact.robot.nominal import nominal_coriolis

        return nominal_coriolis(self.fns, self.arrays, np.asarray(v, dtype=float))

    def coriolis_qd(self) -> np.ndarray:
        """C0(q, q') q', the Coriolis and centrifugal torque at the measured velocity."""
        from puma_contact.robot.nominal import nominal_coriolis_qd

        return nominal_coriolis_qd(self.fns, self.arrays)


class NominalTerms:
    """The unscaled M(q), G(q), TCP and translational Jacobian at rest, as `NominalModel.update`
    gives them (the same C functions in the same order, through MuJoCo's Python functions),
    without numba: for commands that print them (`info`). A test holds the two equal."""

    def __init__(self) -> None:
        self._m = load_robot_model()
        self._d = mujoco.MjData(self._m)
        nv = self._m.nv
        self._full_m = np.zeros((nv, nv))
        self._bias = np.zeros(nv)
        self._jacp = np.zeros((3, nv))
        self._tcp_site = self._m.site("tcp").id

    def update(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Evaluate at q (the terms do not depend on q'; `qd` keeps NominalModel's call)."""
        m, d = self._m, self._d
        d.qpos[:] = q
        d.qvel[:] = 0.0
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_crb(m, d)
        mujoco.mj_fullM(m, d, self._full_m)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, self._bias)
        mujoco.mj_jacSite(m, d, self._jacp, None, self._tcp_site)
        self.M = self._full_m[:N_JOINTS, :N_JOINTS].copy()
        self.G = self._bias[:N_JOINTS].copy()
        self.tcp = d.site_xpos[self._tcp_site].copy()
        self.jac = self._jacp[:, :N_JOINTS].copy()
