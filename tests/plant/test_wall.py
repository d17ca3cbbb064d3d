"""The wall (EXPERIMENT.md section 2) with the real scene: a spring-mounted plate at z = x_e.

The robot is held by a stiff joint PD with gravity compensation from the nominal model,
computed here from `plant.measure()`; disturbances are switched off where they would only
blur the statics.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import pytest
from kinematics import Kinematics

from puma_contact.plant.plant import Plant
from puma_contact.robot.model import load_robot_model
from puma_contact.robot.nominal import NominalModel
from puma_contact.settings import plant_settings, resolve
from puma_contact.tasks.tasks import ArmGeometry

QUIET = {"d_scale": 0.0, "tau_d_scale": 0.0}
REACH = 0.4521


@pytest.fixture(scope="module")
def arm() -> ArmGeometry:
    return ArmGeometry.from_model(load_robot_model())


@pytest.fixture(scope="module")
def nominal() -> NominalModel:
    return NominalModel()


def pose(arm: ArmGeometry, z: float, x: float = REACH, q1: float = 0.0) -> np.ndarray:
    return np.array([q1, *arm.inverse(x, z)])


def hold_torque(nominal: NominalModel, meas, target: np.ndarray, kp: float = 3000.0, kd: float = 300.0):
    nominal.update(meas.q, meas.qd)
    return nominal.G + kp * (target - meas.q) - kd * meas.qd


def hold(plant: Plant, nominal: NominalModel, target, steps: int, record=None) -> None:
    for _ in range(steps):
        meas = plant.measure()
        plant.actuate(hold_torque(nominal, meas, target(meas.t) if callable(target) else target))
        plant.step()
        if record is not None:
            record(plant)


def geom_name(m: mujoco.MjModel, i: int) -> str:
    return mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i)


# --------------------------------------------------------------------------- statics


@pytest.mark.parametrize("k_e", [100.0, 300.0])
def test_pressed_plate_at_rest_gives_k_e_times_deflection(k_e, arm, nominal):
    plant = Plant(plant_settings(resolve(overrides={"wall.k_e": k_e, **QUIET})))
    assert plant.model.jnt_stiffness[plant.model.joint("plate_z").id] == k_e
    offset = 15.0 / k_e  # about 15 N of contact force, well inside the torque limits
    q_hold = pose(arm, plant.x_e + offset)
    plant.reset(q_hold)
    # The reset pushed the plate up to the probe (no start inside the plate).
    assert plant.plate_deflection() == pytest.approx(offset, abs=1e-4)
    hold(plant, nominal, q_hold, 1500)  # 1.5 s
    assert abs(plant.data.qvel[3]) < 1e-5  # the plate is at rest
    assert np.abs(plant.data.qvel[:3]).max() < 1e-5
    defl = plant.plate_deflection()
    assert defl > 0.8 * offset
    measured, model = plant.wall_force(), plant.model_force()
    assert model == pytest.approx(k_e * defl, rel=1e-12)
    assert measured == pytest.approx(k_e * defl, rel=0.01)
    assert measured == pytest.approx(model, rel=0.01)
    assert 10.0 < measured < 20.0
    # The deflection is the TCP's height above x_e, to within the contact penetration.
    assert plant.tcp_position()[2] - plant.x_e == pytest.approx(defl, abs=1e-3)


def test_k_e_is_a_plant_setting_only(arm, nominal):
    """Same pose, k_e 100 vs 300: three times the force for (almost) the same deflection."""
    forces, defl = [], []
    for k_e in (100.0, 300.0):
        plant = Plant(plant_settings(resolve(overrides={"wall.k_e": k_e, **QUIET})))
        q_hold = pose(arm, plant.x_e + 0.03)
        plant.reset(q_hold)
        hold(plant, nominal, q_hold, 1000)
        forces.append(plant.wall_force())
        defl.append(plant.plate_deflection())
    assert forces[1] / forces[0] == pytest.approx(3.0 * defl[1] / defl[0], rel=0.01)
    assert forces[1] / forces[0] == pytest.approx(3.0, rel=0.05)
    # The controller's belief about k_e (the task's z_c) follows the setting, but the plant's
    # spring is set from wall.k_e alone.
    s = resolve(overrides={"wall.k_e": 300.0})
    assert s["wall"]["k_e"] == 300.0 and Plant(plant_settings(s)).k_e == 300.0


@pytest.mark.parametrize("x_e", [0.95, 1.05])
def test_x_e_is_a_plant_setting(x_e, arm, nominal):
    plant = Plant(plant_settings(resolve(overrides={"wall.x_e": x_e, **QUIET})))
    q_hold = pose(arm, x_e + 0.1)
    plant.reset(q_hold)
    hold(plant, nominal, q_hold, 1000)
    assert plant.wall_force() == pytest.approx(100.0 * plant.plate_deflection(), rel=0.01)
    assert plant.tcp_position()[2] - x_e == pytest.approx(plant.plate_deflection(), abs=1e-3)


def test_probe_out_of_contact_reads_exactly_zero(arm, nominal):
    plant = Plant(plant_settings(resolve(overrides=QUIET)))
    q_hold = pose(arm, plant.x_e - 0.2)
    plant.reset(q_hold)
    assert plant.plate_deflection() == 0.0
    forces = []
    hold(plant, nominal, q_hold, 300, record=lambda p: forces.append((p.wall_force(), p.data.ncon)))
    assert all(f == 0.0 for f, _ in forces)
    assert all(n == 0 for _, n in forces)
    assert plant.wall_force() == 0.0
    assert plant.measure().force == 0.0
    assert plant.model_force() == pytest.approx(0.0, abs=1e-6)


def test_plate_never_below_rest_on_slow_release(arm, nominal):
    """Press, then pull away at 5 cm/s: the plate returns to x_e and stays there (1e-4 m)."""
    plant = Plant(plant_settings(resolve(overrides=QUIET)))
    x_e = plant.x_e
    high = pose(arm, x_e + 0.05)

    def target(t: float) -> np.ndarray:
        return high if t < 0.2 else pose(arm, max(x_e - 0.05, x_e + 0.05 - 0.05 * (t - 0.2)))

    plant.reset(high)
    log = []
    hold(plant, nominal, target, 1600, record=lambda p: log.append((p.plate_deflection(), p.wall_force())))
    defl = np.array([d for d, _ in log])
    force = np.array([f for _, f in log])
    assert defl.max() > 0.045 and force.max() > 4.5  # it really pressed
    assert force[-1] == 0.0  # and really let go
    assert defl.min() >= -1e-4


def test_a_freed_plate_dips_at_most_2_mm_and_comes_to_rest(arm, nominal):
    """Press 0.15 m, then pull the probe away as fast as the joint PD can. The default plate
    is undamped (D17): it swings onto its rest stop, which stops it."""
    plant = Plant(plant_settings(resolve(overrides=QUIET)))
    assert plant.model.dof_damping[plant.model.joint("plate_z").dofadr[0]] == 0.0
    high, low = pose(arm, plant.x_e + 0.15), pose(arm, plant.x_e - 0.2)
    plant.reset(high)
    log = []
    hold(
        plant,
        nominal,
        lambda t: high if t < 0.3 else low,
        2000,
        record=lambda p: log.append((p.plate_deflection(), p.wall_force())),
    )
    defl = np.array([d for d, _ in log])
    assert defl[:300].max() > 0.14 and log[-1][1] == 0.0
    assert -2.5e-3 < defl.min() < -1e-3  # below x_e, by millimetres
    assert np.abs(defl[1500:]).max() < 1e-6  # at rest on x_e 1.2 s after the release


def test_critical_damping_keeps_a_freed_plate_above_its_rest(arm, nominal):
    plant = Plant(plant_settings(resolve(overrides={**QUIET, "wall.damping_ratio": 1.0})))
    high, low = pose(arm, plant.x_e + 0.15), pose(arm, plant.x_e - 0.2)
    plant.reset(high)
    log = []
    hold(plant, nominal, lambda t: high if t < 0.3 else low, 1000, record=lambda p: log.append(p.plate_deflection()))
    assert min(log) >= -1e-4


def test_plate_lower_limit_holds_against_a_pull(arm, nominal):
    """Pulling the plate down (negative applied force) leaves it at x_e: it is a one-sided wall."""
    plant = Plant(plant_settings(resolve(overrides=QUIET)))
    q_hold = pose(arm, plant.x_e - 0.2)
    plant.reset(q_hold)
    dof = plant.model.jnt_dofadr[plant.model.joint("plate_z").id]
    mins = []
    for _ in range(500):
        plant.data.qfrc_applied[dof] = -20.0  # survives Plant.step, which only sets joints 1-3
        meas = plant.measure()
        plant.actuate(hold_torque(nominal, meas, q_hold))
        plant.step()
        mins.append(plant.plate_deflection())
    assert min(mins) > -2e-3  # soft limit: 20 N on a constraint of timeconst 4 ms
    assert abs(plant.plate_deflection()) < 1e-3


# --------------------------------------------------------------------------- contacts


def test_only_probe_tip_and_plate_can_collide():
    m = Plant(plant_settings(resolve())).model
    tip, plate = m.geom("probe_tip").id, m.geom("plate").id
    for g in range(m.ngeom):
        assert m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0, geom_name(m, g)
    assert m.npair == 1
    assert {int(m.pair_geom1[0]), int(m.pair_geom2[0])} == {tip, plate}


def test_random_torques_touch_only_the_plate(arm, nominal):
    plant = Plant(plant_settings(resolve()))  # full disturbances as in a run
    m = plant.model
    q_hold = pose(arm, plant.x_e + 0.05)
    plant.reset(q_hold)
    rng = np.random.default_rng(560)
    pairs, n_contacts = set(), 0
    for _ in range(800):
        meas = plant.measure()
        noise = rng.uniform(-1, 1, 3) * plant.torque_limit
        tau = hold_torque(nominal, meas, q_hold, kp=300.0, kd=30.0) + noise
        plant.actuate(np.clip(tau, -plant.torque_limit, plant.torque_limit))
        plant.step()
        for i in range(plant.data.ncon):
            c = plant.data.contact[i]
            pairs.add(frozenset((geom_name(m, c.geom1), geom_name(m, c.geom2))))
            n_contacts += 1
    assert n_contacts > 100  # the probe really was pressing
    assert pairs == {frozenset(("probe_tip", "plate"))}


def test_measured_force_sums_contact_normal_forces(arm, nominal):
    plant = Plant(plant_settings(resolve(overrides=QUIET)))
    q_hold = pose(arm, plant.x_e + 0.08)
    plant.reset(q_hold)
    hold(plant, nominal, q_hold, 200)
    assert plant.data.ncon >= 1
    total = 0.0
    f6 = np.zeros(6)
    for i in range(plant.data.ncon):
        mujoco.mj_contactForce(plant.model, plant.data, i, f6)
        total += f6[0]
    assert plant.wall_force() == pytest.approx(total, rel=1e-12)
    assert plant.wall_force() > 5.0


def contact_force_of(plant: Plant, data: mujoco.MjData) -> float:
    """The probe-plate normal force MuJoCo computes for the state in `data` (a copy)."""
    mujoco.mj_forward(plant.model, data)
    f6, total = np.zeros(6), 0.0
    for i in range(data.ncon):
        mujoco.mj_contactForce(plant.model, data, i, f6)
        total += f6[0]
    return max(total, 0.0)


def test_measured_force_is_one_physics_step_late_on_a_moving_probe(arm, nominal):
    """D13: pushing the plate up at 0.1 m/s, the force a tick sees is the contact force of
    the state one step earlier (where the step's own contact solve ran), not of the state
    it measures; the difference is about k_e v dt = 0.01 N per step."""
    # no friction either: the copies below then see the applied force the step will see
    frictionless = {"friction.phi1": 0.0, "friction.phi2": 0.0, "friction.phi3": 0.0}
    plant = Plant(plant_settings(resolve(overrides={**QUIET, **frictionless, "wall.damping_ratio": 0.0})))
    start = plant.x_e + 0.03
    plant.reset(pose(arm, start))
    hold(plant, nominal, pose(arm, start), 300)
    late, current = [], []
    for k in range(300):
        meas = plant.measure()
        target = pose(arm, start + 0.1 * 1e-3 * k)
        plant.actuate(hold_torque(nominal, meas, target))
        before = contact_force_of(plant, copy.copy(plant.data))
        plant.step()
        late.append((plant.wall_force(), before))
        current.append(contact_force_of(plant, copy.copy(plant.data)))
    measured, before = np.array(late).T
    assert measured[-1] > measured[0] + 1.0  # the probe did move into the plate
    np.testing.assert_allclose(measured, before, rtol=1e-9, atol=1e-9)
    lag = np.array(current) - measured
    assert np.median(lag[100:]) > 0.003  # the current state would read more


# --------------------------------------------------------------------------- friction


def test_frictionless_by_default():
    m = Plant(plant_settings(resolve())).model
    pair = m.pair("probe_plate").id
    assert m.pair_dim[pair] == 1


@pytest.mark.parametrize("mu", [0.1, 0.6])
def test_wall_friction_switches_pair_to_condim_3(mu):
    m = Plant(plant_settings(resolve(overrides={"wall.friction": mu}))).model
    pair = m.pair("probe_plate").id
    assert m.pair_dim[pair] == 3
    np.testing.assert_array_equal(m.pair_friction[pair, :2], [mu, mu])


def _sliding_tangential_force(mu: float, arm, nominal) -> tuple[float, float]:
    """Press and swing the waist: (mean |tangential| / normal, mean normal) of the contact."""
    plant = Plant(plant_settings(resolve(overrides={"wall.friction": mu, **QUIET})))
    q0 = pose(arm, plant.x_e + 0.1)
    plant.reset(q0)
    hold(plant, nominal, q0, 300)
    f6 = np.zeros(6)
    ratios, normals = [], []
    for k in range(300):
        target = q0 + np.array([0.5 * (k + 1) * 1e-3, 0.0, 0.0])  # waist at 0.5 rad/s
        meas = plant.measure()
        plant.actuate(hold_torque(nominal, meas, target))
        plant.step()
        if plant.data.ncon and k > 100:
            mujoco.mj_contactForce(plant.model, plant.data, 0, f6)
            ratios.append(np.hypot(f6[1], f6[2]) / f6[0])
            normals.append(f6[0])
    return float(np.mean(ratios)), float(np.mean(normals))


def test_wall_friction_acts_on_a_sliding_probe(arm, nominal):
    r0, n0 = _sliding_tangential_force(0.0, arm, nominal)
    r1, n1 = _sliding_tangential_force(0.5, arm, nominal)
    assert n0 > 5.0 and n1 > 5.0
    assert r0 == 0.0
    assert r1 == pytest.approx(0.5, rel=0.05)  # sliding: tangential force at the friction cone


def test_tcp_is_the_touching_point_when_probe_is_vertical(arm):
    """At q2 + q3 = 0 the probe points straight up and its tip top is the TCP."""
    kin = Kinematics()
    q = np.array([0.0, 0.2, -0.2])
    tcp = kin.tcp(q)
    plant = Plant(plant_settings(resolve()))
    plant.reset(q)
    tip = plant.model.geom("probe_tip").id
    top = plant.data.geom_xpos[tip, 2] + plant.model.geom_size[tip, 0]
    assert top == pytest.approx(tcp[2], abs=1e-12)
    assert plant.plate_deflection() == pytest.approx(max(0.0, tcp[2] - plant.x_e), abs=1e-12)
