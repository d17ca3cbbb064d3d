"""MuJoCo forward kinematics of the robot model's TCP, for checks in tests."""

from __future__ import annotations

import mujoco
import numpy as np

from puma_contact.robot.model import load_robot_model


class Kinematics:
    """TCP position of the robot model at q."""

    def __init__(self) -> None:
        self._m = load_robot_model()
        self._d = mujoco.MjData(self._m)
        self._tcp = self._m.site("tcp").id

    def tcp(self, q: np.ndarray) -> np.ndarray:
        self._d.qpos[:] = q
        mujoco.mj_kinematics(self._m, self._d)
        return self._d.site_xpos[self._tcp].copy()
