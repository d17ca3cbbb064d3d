"""Tasks with known answers: what cannot be reached is refused, and the static holding torque is
MuJoCo's own gravity torque plus J^T (0, 0, lambda_d), computed here without the nominal model."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from puma_contact.robot.model import load_robot_model
from puma_contact.robot.nominal import NominalModel
from puma_contact.settings import SettingsError, resolve
from puma_contact.tasks.tasks import make_task, static_holding_torque


def test_a_point_just_out_of_reach_is_refused():
    task = make_task(resolve())
    task.arm.inverse(0.8, 1.2)  # within reach (at most about 0.818 m at this height)
    with pytest.raises(SettingsError, match=r"the TCP cannot reach x=0\.9500 m, z=1\.2000 m"):
        task.arm.inverse(0.95, 1.2)  # the elbow's cosine would be 1.5


def test_a_sweep_whose_far_end_is_out_of_reach_is_refused():
    # 0.4521 - 0.44 is reachable, 0.4521 + 0.44 is not.
    with pytest.raises(SettingsError, match=r"cannot reach x=0\.8921"):
        make_task(resolve(overrides={"plate_sweep.reach_amplitude": 0.44}))


def test_a_sweep_whose_near_end_is_too_close_to_the_shoulder_is_refused():
    # With the plate at 0.47 m the path runs at shoulder height (0.67 m): 0.2 - 0.15 m is closer to
    # the shoulder than |a2 - elbow-to-TCP| = 0.11 m, while 0.2 m and 0.2 + 0.15 m are reachable.
    overrides = {"wall.x_e": 0.47, "plate_sweep.reach_center": 0.2}
    make_task(resolve(overrides=dict(overrides, **{"plate_sweep.reach_amplitude": 0.05})))
    with pytest.raises(SettingsError, match=r"cannot reach x=0\.0500 m, z=0\.6700 m"):
        make_task(resolve(overrides=dict(overrides, **{"plate_sweep.reach_amplitude": 0.15})))


@pytest.mark.parametrize("reach", [0.3521, 0.45, 0.5521])
def test_static_holding_torque_is_mujocos_gravity_plus_the_push(reach):
    task = make_task(resolve())
    q2, q3 = task.arm.inverse(reach, 1.2)
    m = load_robot_model()
    d = mujoco.MjData(m)
    d.qpos[:3] = [0.0, q2, q3]
    mujoco.mj_forward(m, d)
    jacp = np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jacp, None, m.site("tcp").id)
    expected = d.qfrc_bias[:3] + 20.0 * jacp[2, :3]  # at rest the bias force is gravity alone
    np.testing.assert_allclose(static_holding_torque(task, NominalModel(), reach), expected, rtol=1e-10, atol=1e-10)
