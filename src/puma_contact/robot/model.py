"""The robot model as the controller knows it: M0, C0(q, q')v, G0, TCP and its Jacobian.

The nominal model is its own MuJoCo model of the robot alone (no wall), evaluated at the
*measured* state. It never touches the plant's MjData. Scenario 3's uncertainty (7) is a
scaling of the true terms: M0 = (1 - dM) M, C0 = (1 - dC) C, G0 = (1 - dG) G.

The terms are computed by compiled functions (nominal.py's `nominal_update`,
`nominal_coriolis`, ...) that call MuJoCo's C functions on the nominal model's own MjData,
or, with the setting `nominal = "closed_form"`, evaluate the closed form of
robot/closed_form.py. The compiled loop calls them directly, and nominal.py's `NominalModel`
calls the same functions from Python. This module holds the model's loading and arrays and
imports no numba: `NominalTerms` gives the unscaled terms at rest through MuJoCo's Python
functions, for commands that only print them (`info`).
"""

from __future__ import annotations

import copy
import functools
from typing import TYPE_CHECKING, NamedTuple

import mujoco
import numpy as np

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
