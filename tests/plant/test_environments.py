"""The environments of EXPERIMENT.md section 11: the paper's own spring on the TCP (two- and
one-sided), the wall above or a table below, and the robot without motor inertia or stops."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from puma_contact.experiment import runner
from puma_contact.experiment.loop import Experiment
from puma_contact.plant.plant import Plant
from puma_contact.recording.readback import read_recording
from puma_contact.settings import plant_settings, resolve
from puma_contact.tasks.tasks import make_task

SPRING = {"wall.model": "spring", "controller": "pd", "duration": 0.5}


@pytest.mark.parametrize("side, task", [("above", "paper_joint"), ("below", "plate_sweep"), ("above", "plate_sweep")])
def test_spring_force_read_back_is_k_e_times_the_penetration(tmp_path, side, task):
    """lambda = k_e (penetration along the wall normal), measured one physics step late, as
    the plate's sensor is; the recording holds it to 1e-9. paper_joint from q = 0 starts
    0.21 m inside the wall; plate_sweep starts on its face."""
    s = resolve(overrides={**SPRING, "wall.side": side, "task": task, "wall.k_e": 137.0})
    path = tmp_path / "spring.mcap"
    runner.run_recorded(s, path)
    a = read_recording(path).arrays()
    into = 1.0 if side == "above" else -1.0
    penetration = into * (a["tcp"][:, 2] - s["wall"]["x_e"])
    np.testing.assert_allclose(a["force_model"], 137.0 * penetration, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a["deflection"], penetration, rtol=0, atol=1e-12)
    # the measured force is the spring's at the previous tick's TCP (one step at dt = 1 ms)
    np.testing.assert_allclose(a["force"][1:], 137.0 * penetration[:-1], rtol=0, atol=1e-9)
    assert a["force"][0] == 0.0
    assert np.ptp(penetration) > 1e-3  # the TCP moved: the check is not of a constant


def test_two_sided_spring_pulls_on_the_free_side_and_one_sided_does_not(tmp_path):
    """The TCP of plate_sweep starts on the face and the arm sags away from a table it does
    not press (zero torque command would be simplest; a PD on a desired path off the table
    does the same): two-sided, lambda < 0 pulls it back; one-sided, lambda stays 0."""
    for one_sided in (False, True):
        s = resolve(
            overrides={
                **SPRING,
                "wall.side": "below",
                "task": "plate_sweep",
                "lambda_d": 0.0,
                "k_e_nominal": 100.0,
                "wall.one_sided": one_sided,
                "wall.x_e": 0.75,
            }
        )
        a = Experiment(s).simulate().arrays()
        penetration = -(a["tcp"][:, 2] - 0.75)
        assert (penetration < -1e-4).any()  # on the free side for a while
        if one_sided:
            np.testing.assert_array_equal(a["force_model"], 100.0 * np.maximum(penetration, 0.0))
            assert a["force"].min() == 0.0
        else:
            np.testing.assert_allclose(a["force_model"], 100.0 * penetration, atol=1e-9)
            assert a["force"].min() < -0.01  # it pulls


@pytest.mark.parametrize("side", ["above", "below"])
def test_spring_force_acts_on_the_tcp_out_of_the_wall(side):
    """The generalized force of the applied wrench is J_tcp^T F with F = -into lambda e_z."""
    q, into = np.array([0.2, -0.3, 0.4]), 1.0 if side == "above" else -1.0
    probe = Plant(plant_settings(resolve(overrides=SPRING)))
    probe.reset(q)
    x_e = probe.tcp_position()[2] - into * 0.05  # the TCP 5 cm inside the wall
    plant = Plant(plant_settings(resolve(overrides={**SPRING, "wall.side": side, "wall.x_e": x_e, "tau_d_scale": 0.0})))
    plant.reset(q)
    plant.step()
    m, d = plant.model, plant.data
    force = plant.wall_force()
    assert force == pytest.approx(100.0 * 0.05, rel=1e-9)
    # Before the step, at q: xfrc_applied (a force at the body's centre of mass plus a
    # moment) is the same generalized force as F at the TCP, which is J_tcp^T F.
    d.qpos[:3] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    body = m.site_bodyid[m.site("tcp").id]
    wrench = d.xfrc_applied[body].copy()
    np.testing.assert_allclose(wrench[:3], [0.0, 0.0, -into * force], rtol=1e-12)
    as_applied, at_tcp = np.zeros(m.nv), np.zeros(m.nv)
    mujoco.mj_applyFT(m, d, wrench[:3], wrench[3:], d.xipos[body], body, as_applied)
    mujoco.mj_applyFT(m, d, wrench[:3], np.zeros(3), d.site_xpos[m.site("tcp").id], body, at_tcp)
    jac = np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jac, None, m.site("tcp").id)
    np.testing.assert_allclose(as_applied, at_tcp, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(at_tcp[:3], jac[:, :3].T @ wrench[:3], rtol=1e-9, atol=1e-9)


def test_table_below_is_pressed_downwards_within_the_joint_ranges():
    s = resolve(overrides={"wall.side": "below", "controller": "pd", "duration": 1.5, "d_scale": 0.0})
    task = make_task(s)
    assert task.height == pytest.approx(0.8)
    lo, hi = np.radians([-45.0, -225.0]), np.radians([225.0, 45.0])
    for t in np.linspace(0.0, 30.0, 301):
        q = task.reference(t).q
        assert lo[0] < q[1] < hi[0] and lo[1] < q[2] < hi[1]
    result = Experiment(s).simulate()
    a = result.arrays()
    assert result.status == "completed"
    assert (a["force"][a["t"] > 0.5] > 0).all()  # pressing on the table...
    assert (a["deflection"][a["t"] > 0.5] > 0).all()  # ...which gives downwards
    plant = Experiment(s).plant
    assert plant.model.jnt_range[3].tolist() == [-0.5, 0.0]  # the plate travels down only


def test_motor_inertia_and_joint_limits_can_be_removed():
    s = resolve(overrides={"robot.motor_inertia": False, "robot.joint_limits": False})
    plant = Plant(plant_settings(s))
    assert (plant.model.dof_armature[:3] == 0.0).all()
    assert (plant.model.jnt_limited[:3] == 0).all()
    default = Plant(plant_settings(resolve()))
    np.testing.assert_allclose(default.model.dof_armature[:3], [0.784030, 2.324815, 0.576873])
    from puma_contact.control import make_controller

    nominal = make_controller(s).nominal
    nominal.update(np.zeros(3), np.zeros(3))
    with_motor = make_controller(resolve()).nominal
    with_motor.update(np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(np.diag(with_motor.M - nominal.M), [0.784030, 2.324815, 0.576873], rtol=1e-9)


def test_paper_sim_runs_the_joint_trajectory_beyond_joint_3s_stop():
    s = resolve(overrides={"config": "paper_sim", "controller": "pd", "duration": 4.0})
    result = Experiment(s).simulate()
    assert result.status == "completed"
    q3 = result.arrays()["q"][:, 2]
    assert q3.max() > np.radians(45.0) + 0.1  # past where the stop would be, no fault
