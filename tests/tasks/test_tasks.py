"""Desired trajectories (EXPERIMENT.md section 5): analytic derivatives, geometry, start poses."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from kinematics import Kinematics

from puma_contact.plant.disturbances import mismatched_disturbance
from puma_contact.plant.plant import Plant
from puma_contact.robot.model import load_robot_model
from puma_contact.settings import SettingsError, plant_settings, resolve
from puma_contact.tasks import tasks

TIMES = np.concatenate([np.linspace(0.0, 31.4, 157), [0.5, np.pi, 2 * np.pi, 10 * np.pi]])
H = 1e-5


@pytest.fixture(scope="module")
def kin() -> Kinematics:
    return Kinematics()


def make(task: str, **overrides):
    return tasks.make_task(resolve(overrides={"task": task, **overrides}))


SETTINGS_CASES = [
    {},
    {"wall.k_e": 300.0},
    {"k_e_nominal": 250.0},
    {"wall.x_e": 0.95, "lambda_d": 10.0},
    {"plate_sweep.reach_amplitude": 0.15, "plate_sweep.reach_frequency": 1.3},
]


# --------------------------------------------------------------------------- derivatives


def central(f, t: float, h: float = H) -> np.ndarray:
    return (f(t + h) - f(t - h)) / (2 * h)


@pytest.mark.parametrize("task", ["plate_sweep", "paper_joint"])
@pytest.mark.parametrize("overrides", SETTINGS_CASES)
def test_rates_match_finite_differences(task, overrides):
    traj = make(task, **overrides)
    worst_v = worst_a = 0.0
    for t in TIMES:
        ref = traj.reference(t)
        fd_v = central(lambda s: traj.reference(s).q, t)
        fd_a = central(lambda s: traj.reference(s).qd, t)
        worst_v = max(worst_v, np.abs(ref.qd - fd_v).max())
        worst_a = max(worst_a, np.abs(ref.qdd - fd_a).max())
    assert worst_v < 1e-6
    assert worst_a < 1e-6


@pytest.mark.parametrize("task", ["plate_sweep", "paper_joint"])
def test_rates_are_not_trivial(task):
    traj = make(task)
    qd = np.array([traj.reference(t).qd for t in TIMES])
    qdd = np.array([traj.reference(t).qdd for t in TIMES])
    assert (np.abs(qd).max(axis=0) > 1e-2).all()
    assert (np.abs(qdd).max(axis=0) > 1e-3).all()


# --------------------------------------------------------------------------- plate_sweep geometry


@pytest.mark.parametrize("overrides", SETTINGS_CASES)
def test_plate_sweep_tcp_is_forward_kinematics_of_q_d(overrides, kin):
    s = resolve(overrides={"task": "plate_sweep", **overrides})
    traj = tasks.make_task(s)
    height = s["wall"]["x_e"] + s["lambda_d"] / s["k_e_nominal"]
    p = s["plate_sweep"]
    for t in TIMES:
        ref = traj.reference(t)
        np.testing.assert_allclose(ref.tcp, kin.tcp(ref.q), rtol=0, atol=1e-9)
        assert ref.tcp[2] == pytest.approx(height, abs=1e-12)
        assert ref.force == s["lambda_d"]
        # q1 is the paper's x_d1 and the reach follows x_arm(t) (planar FK at q1 = 0).
        assert ref.q[0] == pytest.approx(p["waist_amplitude"] * np.sin(p["waist_frequency"] * t), abs=1e-15)
        at_zero = kin.tcp(np.array([0.0, ref.q[1], ref.q[2]]))
        want_x = p["reach_center"] + p["reach_amplitude"] * np.sin(p["reach_frequency"] * t)
        assert at_zero[0] == pytest.approx(want_x, abs=1e-9)
        assert at_zero[2] == pytest.approx(height, abs=1e-9)


def test_plate_sweep_default_height_is_1_2(kin):
    ref = make("plate_sweep").reference(0.0)
    assert ref.tcp[2] == pytest.approx(1.2, abs=1e-12)
    assert ref.force == 20.0


def test_plate_sweep_height_uses_the_controllers_k_e_not_the_plate():
    """z_c = x_e + lambda_d / k_e with the controller's k_e: the true wall.k_e is unknown to it."""
    base = make("plate_sweep").reference(1.0)
    stiff_wall = make("plate_sweep", **{"wall.k_e": 300.0}).reference(1.0)
    believed = make("plate_sweep", k_e_nominal=200.0).reference(1.0)
    np.testing.assert_array_equal(stiff_wall.q, base.q)
    assert base.tcp[2] == pytest.approx(1.2, abs=1e-12)
    assert believed.tcp[2] == pytest.approx(1.1, abs=1e-12)


def test_plate_sweep_tcp_velocity_has_no_z(kin):
    """The analytic joint rates keep the TCP on z = const: J q_d' has zero z part."""
    m = load_robot_model()
    d = mujoco.MjData(m)
    jac = np.zeros((3, m.nv))
    traj = make("plate_sweep")
    site = m.site("tcp").id
    horizontal = 0.0
    for t in TIMES[::5]:
        ref = traj.reference(t)
        d.qpos[:] = ref.q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, jac, None, site)
        v = jac @ ref.qd
        assert abs(v[2]) < 1e-12
        horizontal = max(horizontal, np.abs(v[:2]).max())
    assert horizontal > 0.05


def test_plate_sweep_elbow_up_branch_through_zero(kin):
    """The IK branch is the one through q = 0: at the TCP of q = 0 it returns q = 0."""
    arm = tasks.ArmGeometry.from_model(load_robot_model())
    tcp0 = kin.tcp(np.zeros(3))
    q2, q3 = arm.inverse(0.4521, tcp0[2])
    assert q2 == pytest.approx(0.0, abs=1e-6) and q3 == pytest.approx(0.0, abs=1e-6)
    assert tcp0 == pytest.approx([0.4521, -0.15005, 1.21363], abs=1e-5)
    for q in ([0.0, 0.3, -0.5], [0.0, -0.4, 0.4], [0.0, 0.8, -1.2]):
        x, z = arm.forward(q[1], q[2])
        np.testing.assert_allclose(kin.tcp(np.array(q))[[0, 2]], [x, z], atol=1e-12)
        np.testing.assert_allclose(arm.inverse(x, z), q[1:], atol=1e-9)


@pytest.mark.parametrize("overrides", SETTINGS_CASES)
def test_plate_sweep_initial_q_touches_undeflected_plate(overrides, kin):
    s = resolve(overrides={"task": "plate_sweep", **overrides})
    q0 = tasks.make_task(s).initial_q()
    assert q0.shape == (3,)
    assert q0[0] == 0.0
    tcp = kin.tcp(q0)
    assert tcp[2] == pytest.approx(s["wall"]["x_e"], abs=1e-9)
    assert tcp[0] == pytest.approx(s["plate_sweep"]["reach_center"], abs=1e-9)
    assert tcp[1] == pytest.approx(-0.15005, abs=1e-9)
    # Elbow up: same branch as the reference.
    ref = tasks.make_task(s).reference(0.0)
    assert abs(q0[1] - ref.q[1]) < 0.6 and abs(q0[2] - ref.q[2]) < 0.6


def test_plate_sweep_start_is_nearly_undeflected():
    """The plant's reset at the start pose leaves the plate at (almost) rest: lambda(0) ~ 0.

    The touching point is the tip sphere's top, which for a probe tilted by q2 + q3 lies
    r (1 - cos(q2 + q3)) above the TCP, so a few hundredths of a millimetre are allowed.
    """
    s = resolve(overrides={"task": "plate_sweep"})
    q0 = tasks.make_task(s).initial_q()
    plant = Plant(plant_settings(s))
    plant.reset(q0)
    tilt = q0[1] + q0[2]
    assert plant.plate_deflection() == pytest.approx(0.01 * (1 - np.cos(tilt)), abs=1e-9)
    assert plant.plate_deflection() < 1e-4
    assert plant.wall_force() == 0.0
    # The motors start at rest; the links move with the slip rate d(0) from the start (D12).
    np.testing.assert_array_equal(plant.measure().qd, 0.0)
    np.testing.assert_array_equal(plant.data.qvel[:3], s["d_scale"] * mismatched_disturbance(0.0))
    assert plant.data.qvel[3] == 0.0  # the plate at rest


# --------------------------------------------------------------------------- paper_joint


def test_paper_joint_formula_and_start(kin):
    s = resolve(overrides={"task": "paper_joint"})
    traj = tasks.make_task(s)
    np.testing.assert_array_equal(traj.initial_q(), np.zeros(3))
    np.testing.assert_allclose(traj.reference(0.0).q, 0.0, atol=0)
    w = np.array([0.2, 0.1, 0.5])
    for t in TIMES:
        ref = traj.reference(t)
        np.testing.assert_allclose(ref.q, 1.5 * np.sin(w * t), atol=1e-15)
        np.testing.assert_allclose(ref.qd, 1.5 * w * np.cos(w * t), atol=1e-15)
        np.testing.assert_allclose(ref.qdd, -1.5 * w * w * np.sin(w * t), atol=1e-15)
        np.testing.assert_allclose(ref.tcp, kin.tcp(ref.q), atol=1e-12)
        assert ref.force == 20.0


def test_paper_joint_start_is_above_the_wall():
    """q = 0 puts the TCP at 1.2136 m > x_e: the plate starts deflected to touch it (section 5)."""
    s = resolve(overrides={"task": "paper_joint"})
    plant = Plant(plant_settings(s))
    plant.reset(tasks.make_task(s).initial_q())
    assert plant.plate_deflection() == pytest.approx(1.21363 - 1.0, abs=1e-4)
    assert plant.tcp_position()[2] == pytest.approx(1.21363, abs=1e-5)


# --------------------------------------------------------------------------- unreachable


@pytest.mark.parametrize("x_e", [3.0, 1.8, -0.5])
def test_unreachable_wall_is_a_settings_error(x_e):
    s = resolve(overrides={"task": "plate_sweep", "wall.x_e": x_e})
    with pytest.raises(SettingsError, match="x_e"):
        tasks.make_task(s)


def test_unreachable_sweep_reach_is_a_settings_error():
    s = resolve(overrides={"plate_sweep.reach_center": 1.5})
    with pytest.raises(SettingsError):
        tasks.make_task(s)


def test_unreachable_wall_message_is_one_line():
    s = resolve(overrides={"wall.x_e": 3.0})
    with pytest.raises(SettingsError) as info:
        tasks.make_task(s)
    assert "\n" not in str(info.value)
