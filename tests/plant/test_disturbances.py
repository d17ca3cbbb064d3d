"""The plant's disturbance terms (EXPERIMENT.md section 3) against hand-written formulas.

Friction (2), the matched tau_d of (66)/(67) and the mismatched d(t) of (65) are checked
as pure functions, then inside `Plant.step()`: the applied joint force, the ground truth
the plant logs, and the exact slip d_scale * int d dt added to the joint positions.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.integrate import quad

from puma_contact.plant import disturbances
from puma_contact.plant.plant import Plant
from puma_contact.settings import plant_settings, resolve

PAPER_FRICTION = dict(phi1=0.2, gamma1=1.0, phi2=0.5, gamma2=0.5, phi3=0.5, gamma3=0.5)
TIMES = np.linspace(-3.0, 40.0, 431)
RNG = np.random.default_rng(65)


# Hand-written from the paper, scalar by scalar (no numpy broadcasting shared with src).
def friction_ref(v: float) -> float:
    return 0.2 * (math.tanh(1.0 * v) - math.tanh(0.5 * v)) + 0.5 * math.tanh(0.5 * v) + 0.5 * v


def tau_d_ref(t: float, a: float) -> list[float]:
    return [a * math.cos(4.5 * t), a * math.sin(3.5 * t), a * math.sin(4.5 * t)]


def d_ref(t: float) -> list[float]:
    return [
        math.cos(2.5 * t) - 2 * math.cos(3.5 * t),
        2 * math.cos(3.5 * t) - math.sin(2.5 * t),
        math.sin(2.5 * t) + 2 * math.cos(3.5 * t),
    ]


# --------------------------------------------------------------------------- pure functions


def test_default_settings_hold_the_paper_friction_and_amplitudes():
    s = resolve()
    assert s["friction"] == PAPER_FRICTION
    assert s["tau_d_amplitude"] == 1.5
    assert resolve(scenario=2)["tau_d_amplitude"] == 5.0
    assert resolve(scenario=3)["tau_d_amplitude"] == 1.5
    assert s["d_scale"] == 1.0 and s["tau_d_scale"] == 1.0


def test_joint_friction_formula():
    qd = np.concatenate([np.linspace(-6, 6, 241), RNG.normal(0, 3, 200), [0.0, 1e-9, -1e-9]])
    got = disturbances.joint_friction(qd, **PAPER_FRICTION)
    want = np.array([friction_ref(v) for v in qd])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-14)
    # Odd in q', zero at rest, and the viscous term dominates at high speed.
    np.testing.assert_allclose(disturbances.joint_friction(-qd, **PAPER_FRICTION), -got, atol=1e-14)
    assert disturbances.joint_friction(np.zeros(3), **PAPER_FRICTION).tolist() == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(disturbances.joint_friction(np.array([100.0]), **PAPER_FRICTION), [50.5], atol=1e-12)


def test_joint_friction_parameters_are_used():
    """Each parameter must enter where (2) puts it (guards against swapped gammas)."""
    qd = np.array([-2.0, 0.3, 1.7])
    params = dict(phi1=0.7, gamma1=2.0, phi2=0.3, gamma2=0.25, phi3=0.1, gamma3=4.0)
    want = 0.7 * (np.tanh(2.0 * qd) - np.tanh(0.25 * qd)) + 0.3 * np.tanh(4.0 * qd) + 0.1 * qd
    np.testing.assert_allclose(disturbances.joint_friction(qd, **params), want, atol=1e-14)


@pytest.mark.parametrize("amplitude", [1.5, 5.0])
def test_matched_disturbance_formula(amplitude):
    for t in TIMES:
        np.testing.assert_allclose(
            disturbances.matched_disturbance(t, amplitude), tau_d_ref(t, amplitude), rtol=0, atol=1e-13
        )
    # Peak amplitude over a fine grid is the amplitude.
    grid = np.linspace(0, 20, 20001)
    peaks = np.max(np.abs([disturbances.matched_disturbance(t, amplitude) for t in grid]), axis=0)
    np.testing.assert_allclose(peaks, amplitude, rtol=1e-5)


def test_mismatched_disturbance_formula():
    for t in TIMES:
        np.testing.assert_allclose(disturbances.mismatched_disturbance(t), d_ref(t), rtol=0, atol=1e-13)
    np.testing.assert_allclose(disturbances.mismatched_disturbance(0.0), [-1.0, 2.0, 2.0], atol=1e-15)


def test_mismatched_integral_matches_quadrature():
    intervals = [(0.0, 1.0), (0.0, 30.0), (1.234, 1.235), (5.0, 5.0005), (-2.0, 3.0), (17.3, 29.9)]
    intervals += [tuple(sorted(RNG.uniform(0, 30, 2))) for _ in range(20)]
    for a, b in intervals:
        diff = disturbances.mismatched_integral(b) - disturbances.mismatched_integral(a)
        for j in range(3):
            want, _err = quad(lambda t, j=j: d_ref(t)[j], a, b, limit=400, epsabs=1e-12, epsrel=1e-12)
            assert diff[j] == pytest.approx(want, abs=1e-10), (a, b, j)


def test_mismatched_integral_derivative_is_d():
    h = 1e-5
    for t in TIMES[::7]:
        rate = (disturbances.mismatched_integral(t + h) - disturbances.mismatched_integral(t - h)) / (2 * h)
        np.testing.assert_allclose(rate, d_ref(t), atol=1e-8)


# --------------------------------------------------------------------------- in the plant


def make_plant(**overrides) -> Plant:
    return Plant(plant_settings(resolve(overrides=overrides)))


def set_state(plant: Plant, t: float, q: np.ndarray, qd: np.ndarray) -> None:
    """A state well out of contact (TCP below the plate), the motors moving at qd, at time t."""
    plant.reset(q)
    plant.set_motion(t, qd)
    mujoco.mj_forward(plant.model, plant.data)


Q_FREE = np.array([0.3, -0.6, 0.2])  # TCP about 0.83 m high, far below x_e = 1
STATES = [
    (0.0, np.array([0.0, 0.0, 0.0])),
    (0.731, np.array([0.4, -1.3, 2.2])),
    (12.345, np.array([-2.5, 0.05, -0.7])),
    (29.5, np.array([1.0, 1.0, -1.0])),
]


@pytest.mark.parametrize("t0, qd0", STATES)
@pytest.mark.parametrize("scenario, amplitude", [(1, 1.5), (2, 5.0)])
def test_plant_applies_matched_disturbance_and_friction(t0, qd0, scenario, amplitude):
    # Without the slip, whose own generalised force (apply_slip) would add to qfrc_applied.
    plant = make_plant(scenario=scenario, d_scale=0.0)
    set_state(plant, t0, Q_FREE, qd0)
    plant.actuate(np.array([1.0, -2.0, 3.0]))
    plant.step()
    friction = np.array([friction_ref(v) for v in qd0])
    tau_d = np.array(tau_d_ref(t0, amplitude))
    np.testing.assert_allclose(plant.data.qfrc_applied[:3], -(tau_d + friction), rtol=0, atol=1e-12)
    assert plant.data.qfrc_applied[3] == 0.0  # the plate gets no disturbance
    np.testing.assert_array_equal(plant.truth[:3], 0.0)
    np.testing.assert_allclose(plant.truth[3:6], tau_d, atol=1e-12)
    np.testing.assert_allclose(plant.truth[6:], friction, atol=1e-12)
    assert plant.time == pytest.approx(t0 + 0.001, abs=1e-12)


def test_applied_force_is_what_mujoco_integrates():
    """qfrc_applied really acts: the velocity change differs by M^-1 qfrc between tau_d on/off."""
    t0, qd0 = 0.2, np.array([0.5, -0.4, 0.3])
    on, off = make_plant(), make_plant(tau_d_scale=0.0)
    for p in (on, off):
        set_state(p, t0, Q_FREE, qd0)
        p.step()
    dv = on.data.qvel[:3] - off.data.qvel[:3]
    assert np.abs(dv).max() > 1e-5
    # Expected: -dt * M_eff^-1 tau_d; with implicitfast and no velocity-dependent extra term
    # (friction identical in both) the difference is linear in tau_d.
    tau_d = np.array(tau_d_ref(t0, 1.5))
    M = np.zeros((on.model.nv, on.model.nv))
    mujoco.mj_fullM(on.model, on.data, M)
    np.testing.assert_allclose(dv, -0.001 * np.linalg.solve(M[:3, :3], tau_d), rtol=2e-2, atol=1e-7)


@pytest.mark.parametrize("t0, qd0", STATES)
def test_slip_is_motion_whose_integral_is_exact(t0, qd0):
    """x1' = x2 + d (4): the links move at x2 plus the step's slip rate, the positions take the
    exact integral of d, and x2 itself keeps the dynamics of (1), as without the slip."""
    with_slip, without = make_plant(d_scale=1.0), make_plant(d_scale=0.0)
    for p in (with_slip, without):
        set_state(p, t0, Q_FREE, qd0)
        p.actuate(np.array([5.0, 10.0, -3.0]))
        p.step()
    t1 = with_slip.time
    assert t1 == without.time
    want = [quad(lambda t, j=j: d_ref(t)[j], t0, t1, epsabs=1e-15, epsrel=1e-14)[0] for j in range(3)]
    dq = with_slip.data.qpos[:3] - without.data.qpos[:3]
    np.testing.assert_allclose(dq, want, rtol=0, atol=1e-12)
    assert np.abs(dq).max() > 1e-4  # ~1 mrad per step: the check is not vacuous
    # The slip is motion: MuJoCo's joint velocity (what the contact sees) carries its rate ...
    np.testing.assert_allclose(with_slip.data.qvel[:3] - without.data.qvel[:3], np.array(want) / 0.001, atol=1e-9)
    # ... while the motors' rate x2 (what the rate sensor reads) is the same as without it.
    np.testing.assert_allclose(with_slip.measure().qd, without.measure().qd, rtol=0, atol=1e-12)
    assert with_slip.data.qpos[3] == without.data.qpos[3]
    # The truth logs d (scaled) for the plant with d_scale = 1 and zero for d_scale = 0.
    np.testing.assert_allclose(with_slip.truth[:3], d_ref(t0), atol=1e-12)
    assert without.truth[:3].tolist() == [0.0, 0.0, 0.0]
    # The controller's encoder (measure) includes the slip.
    np.testing.assert_array_equal(with_slip.measure().q, with_slip.data.qpos[:3])


def test_x2_keeps_the_dynamics_of_1_over_many_steps_of_slip():
    """Over 300 steps the motors' rate x2 with the slip follows (1) at the slipped positions:
    MuJoCo's bias force at the links' velocity x2 + s is taken back to C(q, x2) x2 + G. Without
    that correction x2 drifts by the Coriolis torque of the slip rate (checked: > 1e-3 rad/s)."""
    plant = make_plant(d_scale=1.0, tau_d_scale=0.0, **{"robot.joint_limits": False})  # joint 2's stop at 115
    set_state(plant, 0.4, Q_FREE, np.array([0.3, -0.2, 0.1]))
    m, d = plant.model, plant.data
    nominal = mujoco.MjData(m)
    worst = 0.0
    for _ in range(300):
        x2 = plant.measure().qd
        # The same step of x2 from the same positions, computed without any slip.
        nominal.qpos[:], nominal.qvel[:] = d.qpos, d.qvel
        nominal.qvel[:3] = x2
        nominal.time = d.time
        nominal.qfrc_applied[:] = 0.0
        nominal.qfrc_applied[:3] = -disturbances.joint_friction(x2, **PAPER_FRICTION)
        nominal.ctrl[:] = d.ctrl
        mujoco.mj_step(m, nominal)
        plant.step()
        worst = max(worst, float(np.abs(plant.measure().qd - nominal.qvel[:3]).max()))
    assert worst < 1e-9
    assert np.abs(plant.measure().q - Q_FREE).max() > 0.1  # the slip moved the links


@pytest.mark.parametrize("scale", [0.0, 0.25, 1.0, 2.5])
def test_d_scale_scales_slip_linearly(scale):
    t0, qd0 = 3.3, np.array([0.2, 0.1, -0.1])
    base, scaled = make_plant(d_scale=0.0), make_plant(d_scale=scale)
    for p in (base, scaled):
        set_state(p, t0, Q_FREE, qd0)
        p.step()
    np.testing.assert_allclose(scaled.measure().qd, base.measure().qd, rtol=0, atol=1e-12)
    slip = disturbances.mismatched_integral(base.time) - disturbances.mismatched_integral(t0)
    np.testing.assert_allclose(scaled.data.qpos[:3] - base.data.qpos[:3], scale * slip, rtol=0, atol=1e-13)
    np.testing.assert_allclose(scaled.truth[:3], scale * np.array(d_ref(t0)), atol=1e-12)


@pytest.mark.parametrize("scale", [0.0, 0.5, 1.0, 3.0])
@pytest.mark.parametrize("scenario, amplitude", [(1, 1.5), (2, 5.0)])
def test_tau_d_scale_scales_matched_term_linearly(scale, scenario, amplitude):
    t0, qd0 = 1.9, np.array([0.7, -0.2, 0.4])
    plant = make_plant(scenario=scenario, tau_d_scale=scale, d_scale=0.0)  # no slip force in qfrc_applied
    set_state(plant, t0, Q_FREE, qd0)
    plant.step()
    tau_d = scale * np.array(tau_d_ref(t0, amplitude))
    friction = np.array([friction_ref(v) for v in qd0])
    np.testing.assert_allclose(plant.truth[3:6], tau_d, atol=1e-12)
    np.testing.assert_allclose(plant.data.qfrc_applied[:3], -(tau_d + friction), atol=1e-12)


def test_tau_d_amplitude_setting_overrides_scenario():
    plant = make_plant(tau_d_amplitude=2.0, tau_d_scale=1.5)
    set_state(plant, 0.4, Q_FREE, np.zeros(3))
    plant.step()
    np.testing.assert_allclose(plant.truth[3:6], tau_d_ref(0.4, 3.0), atol=1e-12)


def test_friction_settings_reach_the_plant():
    params = dict(phi1=0.0, gamma1=1.0, phi2=0.0, gamma2=0.5, phi3=2.0, gamma3=0.5)
    plant = make_plant(**{f"friction.{k}": v for k, v in params.items()}, tau_d_scale=0.0, d_scale=0.0)
    qd0 = np.array([0.3, -0.6, 1.2])
    set_state(plant, 0.0, Q_FREE, qd0)
    plant.step()
    np.testing.assert_allclose(plant.truth[6:], 2.0 * qd0, atol=1e-14)
    np.testing.assert_allclose(plant.data.qfrc_applied[:3], -2.0 * qd0, atol=1e-14)


def test_disturbances_follow_sim_time_over_steps():
    """Over several steps qfrc_applied always uses the time and velocity before the step."""
    plant = make_plant(scenario=2, d_scale=0.0)  # no slip force in qfrc_applied
    set_state(plant, 0.0, Q_FREE, np.array([0.5, 0.5, -0.5]))
    rng = np.random.default_rng(3)
    for _ in range(50):
        t0, qd0 = plant.time, plant.data.qvel[:3].copy()
        plant.actuate(rng.uniform(-20, 20, 3))
        plant.step()
        want = -(np.array(tau_d_ref(t0, 5.0)) + np.array([friction_ref(v) for v in qd0]))
        np.testing.assert_allclose(plant.data.qfrc_applied[:3], want, atol=1e-12)
