"""The robot model as the controller knows it: M0, C0(q, q')v, G0, TCP and its Jacobian.

The nominal model is its own MuJoCo model of the robot alone (no wall), evaluated at the
*measured* state. It never touches the plant's MjData. Scenario 3's uncertainty (7) is a
scaling of the true terms: M0 = (1 - dM) M, C0 = (1 - dC) C, G0 = (1 - dG) G.
"""

from __future__ import annotations

import mujoco
import numpy as np

from puma_contact.robot.resources import assets_dir

N_JOINTS = 3


def load_robot_model() -> mujoco.MjModel:
    """The PUMA 560 of assets/puma560.xml, without the wall."""
    return mujoco.MjModel.from_xml_path(str(assets_dir() / "puma560.xml"))


def load_scene_model() -> mujoco.MjModel:
    """The experiment scene of assets/scene.xml: robot, plate wall and their contact pair."""
    return mujoco.MjModel.from_xml_path(str(assets_dir() / "scene.xml"))


class NominalModel:
    """Rigid-body terms of joints 1-3 at a given (q, q'), with the uncertainty scaling of (7).

    Call `update(q, qd)` once per control tick, then read `M`, `G`, `tcp`, `jac` and call
    `coriolis(v)` for C0(q, q') v.
    """

    def __init__(self, dM: float = 0.0, dC: float = 0.0, dG: float = 0.0) -> None:
        self._m = load_robot_model()
        self._d = mujoco.MjData(self._m)
        self._m_scale = 1.0 - dM
        self._c_scale = 1.0 - dC
        self._g_scale = 1.0 - dG
        self._tcp_id = mujoco.mj_name2id(self._m, mujoco.mjtObj.mjOBJ_SITE, "tcp")
        self._qd = np.zeros(N_JOINTS)
        self._full_m = np.zeros((self._m.nv, self._m.nv))
        self._jacp = np.zeros((3, self._m.nv))
        self._bias = np.zeros(self._m.nv)
        self._gravity = np.zeros(self._m.nv)
        self.M = np.zeros((N_JOINTS, N_JOINTS))
        self.G = np.zeros(N_JOINTS)
        self.tcp = np.zeros(3)
        self.jac = np.zeros((3, N_JOINTS))

    def update(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Evaluate M0, G0, the TCP position and its translational Jacobian at (q, q')."""
        m, d = self._m, self._d
        d.qpos[:] = q
        d.qvel[:] = 0.0
        self._qd[:] = qd
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_crb(m, d)
        mujoco.mj_fullM(m, d, self._full_m)
        self.M[:] = self._m_scale * self._full_m
        # With q' = 0 the bias force is gravity alone.
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, self._bias)
        self._gravity[:] = self._bias
        self.G[:] = self._g_scale * self._bias
        self.tcp[:] = d.site_xpos[self._tcp_id]
        mujoco.mj_jacSite(m, d, self._jacp, None, self._tcp_id)
        self.jac[:] = self._jacp

    def _bias_at(self, x: np.ndarray) -> np.ndarray:
        """MuJoCo's bias force (C(q, x) x + G) at velocity x, unscaled."""
        self._d.qvel[:] = x
        mujoco.mj_comVel(self._m, self._d)
        mujoco.mj_rne(self._m, self._d, 0, self._bias)
        return self._bias.copy()

    def coriolis(self, v: np.ndarray) -> np.ndarray:
        """C0(q, q') v in Christoffel form: [h(q' + v) - h(q' - v)] / 4.

        h(x) = C(q, x) x is quadratic in x, so the difference is exact; gravity cancels in it.
        """
        return self._c_scale * 0.25 * (self._bias_at(self._qd + v) - self._bias_at(self._qd - v))

    def coriolis_qd(self) -> np.ndarray:
        """C0(q, q') q', the Coriolis and centrifugal torque at the measured velocity."""
        return self._c_scale * (self._bias_at(self._qd) - self._gravity)
