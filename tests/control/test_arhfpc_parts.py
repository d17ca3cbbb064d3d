"""The parts of ARHFPC (EXPERIMENT.md section 7) and the baselines' position laws, one by one.

Command filter (18) against its closed form; RBF basis (11) against a direct computation;
the sign and leakage of the adaptive law (25); the ADS (26) with deviation D3 and its
linearly implicit step; both disturbance observers on a double integrator with a known d,
against their linear transfer functions (D2); the fuzzy gain tables (D6); the rule that
controllers only see Measurement and Reference; reset(); and PD (61), SMC (62)/(D5),
backstepping (63) and one full ARHFPC tick pair against hand computations.

No Plant is built anywhere in this file.
"""

from __future__ import annotations

import ast
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from kinematics import Kinematics

import puma_contact.control as controllers_pkg
import puma_contact.robot.model as nominal_module
from puma_contact.control import make_controller
from puma_contact.control.arhfpc import position_law as arhfpc_position_law
from puma_contact.control.compiled import force_advance, force_command
from puma_contact.control.parts.filters import filter_decay, filter_rate, low_pass_filter
from puma_contact.control.parts.force import DKI_RULES, DKP_RULES, fuzzy_gains, memberships
from puma_contact.control.parts.observers import disturbance_observer, mdo_rate, observer_signal, standard_rate
from puma_contact.control.parts.rbf import adaptive_law, diagonal_centres, rbf_features
from puma_contact.control.parts.saturation import auxiliary_saturation_system, saturate
from puma_contact.control.state import INTEGRAL, KI, KP
from puma_contact.interfaces import Measurement
from puma_contact.interfaces import Observer as ObserverKind
from puma_contact.plant import plant as plant_module
from puma_contact.robot.nominal import NominalModel
from puma_contact.settings import resolve
from puma_contact.tasks.tasks import Reference

PERIOD = 1e-3  # s, the control period of the defaults
LIMIT = np.array([50.0, 50.0, 30.0])  # N m, saturation (9)
LAMBDA_D = 20.0  # N
Q_CENTRE = np.array([0.0, -0.50500207, 0.40516636])  # plate_sweep start pose (TCP on the plate)

# The rule tables of EXPERIMENT.md section 7 step 8, written out (rows: error N, Z, P;
# columns: rate N, Z, P), as increments of Kp and Ki.
P_KP, P_KI = 5.0, 2.5
TABLE_DKP = np.array([[P_KP, P_KP, 0.0], [0.0, 0.0, 0.0], [0.0, P_KP, P_KP]])
TABLE_DKI = np.array([[-P_KI, -P_KI, 0.0], [P_KI, P_KI, P_KI], [0.0, -P_KI, -P_KI]])


# --------------------------------------------------------------------------- helpers


@pytest.fixture(scope="module")
def kinematics() -> Kinematics:
    return Kinematics()


def hand_inputs(kinematics: Kinematics, n: int, seed: int = 7) -> list[tuple[Measurement, Reference]]:
    """Measurements and references made by hand: a smooth desired motion near the plate
    pose, a measured state off it by a few centiradians, a force swinging across lambda_d
    (so that both signs of the error, and fast rates, reach the fuzzy rules)."""
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0.0, 2.0 * np.pi, 3)
    amp, w = np.array([0.3, 0.05, 0.05]), np.array([0.2, 0.5, 0.5])
    out = []
    for k in range(n):
        t = k * PERIOD
        q_d = Q_CENTRE + amp * np.sin(w * t + phase)
        qd_d = amp * w * np.cos(w * t + phase)
        qdd_d = -amp * w * w * np.sin(w * t + phase)
        offset = np.array([0.03, -0.02, 0.025]) * np.cos(3.0 * t) + 1e-4 * rng.standard_normal(3)
        q = q_d + offset
        qd = qd_d + np.array([0.1, -0.05, 0.08]) * np.sin(4.0 * t + 0.3) + 1e-3 * rng.standard_normal(3)
        force = LAMBDA_D + 6.0 + 10.0 * math.sin(40.0 * t) + 0.1 * rng.standard_normal()
        out.append((Measurement(t, q, qd, force), Reference(q_d, qd_d, qdd_d, kinematics.tcp(q_d), LAMBDA_D)))
    return out


def drive(ctrl, inputs) -> tuple[np.ndarray, np.ndarray]:
    """compute() then advance(sat(tau)) per tick, as loop.py does; (torques, internals)."""
    torques, internals = [], []
    for meas, ref in inputs:
        tau = ctrl.compute(meas, ref)
        torques.append(np.array(tau, dtype=float))
        ctrl.advance(saturate(tau, LIMIT))
        internals.append(np.array(ctrl.internals(), dtype=float))
    return np.array(torques), np.array(internals)


CONTROLLER_CASES = {
    "arhfpc-paper": {"controller": "arhfpc", "preset": "paper"},
    "arhfpc-contact": {"controller": "arhfpc", "preset": "contact"},
    "arhfpc-paper-standard-observer": {"controller": "arhfpc", "preset": "paper", "arhfpc.observer": "standard"},
    "pd": {"controller": "pd"},
    "smc": {"controller": "smc"},
    "backstepping": {"controller": "backstepping"},
}


def build(case: str, **extra):
    return make_controller(resolve(overrides={**CONTROLLER_CASES[case], **extra}))


def tri(x: float, scale: float) -> list[float]:
    """Triangular N, Z, P written out by hand, saturated outside +-scale."""
    u = x / scale
    if u <= -1.0:
        return [1.0, 0.0, 0.0]
    if u >= 1.0:
        return [0.0, 0.0, 1.0]
    if u < 0.0:
        return [-u, 1.0 + u, 0.0]
    return [0.0, 1.0 - u, u]


def hand_fuzzy(error: float, rate: float) -> tuple[float, float]:
    """(dKp, dKi) by product inference and centre-average defuzzification, by hand."""
    me, mr = tri(error, 20.0), tri(rate, 200.0)
    num_p = num_i = den = 0.0
    for i in range(3):
        for j in range(3):
            wgt = me[i] * mr[j]
            num_p += wgt * TABLE_DKP[i, j]
            num_i += wgt * TABLE_DKI[i, j]
            den += wgt
    return num_p / den, num_i / den


def gaussian(z: np.ndarray, c: float, eta: float) -> float:
    return math.exp(-sum((zi - c) ** 2 for zi in z) / eta**2)


def christoffel_coriolis(nom: NominalModel, q: np.ndarray, qd: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """C(q, q') from the Christoffel symbols of M(q), M by central differences."""
    dm = np.zeros((3, 3, 3))
    for k in range(3):
        e = np.zeros(3)
        e[k] = eps
        nom.update(q + e, qd)
        plus = nom.M.copy()
        nom.update(q - e, qd)
        dm[:, :, k] = (plus - nom.M) / (2 * eps)
    nom.update(q, qd)
    # c_ijk = 0.5 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i)
    c = 0.5 * (dm + dm.transpose(0, 2, 1) - dm.transpose(2, 1, 0))
    return np.einsum("ijk,k->ij", c, qd)


# --------------------------------------------------------------------------- 1. filter (18)


class Filter:
    """The command filter (18) as the controller steps it: v(0) = alpha(0), then
    v <- low_pass_filter(v, alpha, exp(-T/T0)) once per tick."""

    def __init__(self, t0_const: float, period: float) -> None:
        self.t0, self.decay, self.v = t0_const, filter_decay(t0_const, period), None

    def output(self, alpha):
        if self.v is None:
            self.v = np.array(alpha, dtype=float)
        return self.v, filter_rate(self.v, alpha, self.t0)

    def advance(self, alpha):
        self.v = low_pass_filter(self.v, alpha, self.decay)


def test_filter_step_response_matches_closed_form():
    t0_const, n = 0.01, 400
    v0, a = np.array([0.7, -1.3, 2.0]), np.array([-0.4, 0.9, 2.0 - 3.1])
    f = Filter(t0_const, PERIOD)
    v, v_dot = f.output(v0)
    np.testing.assert_array_equal(v, v0)  # v(0) = alpha(0) on the first call
    np.testing.assert_array_equal(v_dot, np.zeros(3))
    for k in range(1, n + 1):
        f.advance(a)  # input a held over [(k-1)T, kT)
        v, v_dot = f.output(a)
        t = k * PERIOD
        exact = a + (v0 - a) * math.exp(-t / t0_const)
        np.testing.assert_allclose(v, exact, rtol=0, atol=1e-12)
        np.testing.assert_allclose(v_dot, (a - v) / t0_const, rtol=0, atol=1e-15)
        exact_rate = -(v0 - a) / t0_const * math.exp(-t / t0_const)
        np.testing.assert_allclose(v_dot, exact_rate, rtol=0, atol=1e-12 / t0_const)


def test_filter_decay_is_the_exact_one():
    assert filter_decay(0.01, PERIOD) == math.exp(-0.1)
    v, alpha = np.array([1.0, -2.0, 0.0]), np.array([0.5, 0.5, 0.5])
    np.testing.assert_array_equal(low_pass_filter(v, alpha, 0.25), alpha + (v - alpha) * 0.25)
    np.testing.assert_array_equal(filter_rate(v, alpha, 0.01), (alpha - v) / 0.01)


def test_filter_as_the_controller_calls_it_delays_a_step_by_one_tick():
    """output(alpha_k) then advance(alpha_k): a step at tick 1 is seen from tick 2 on."""
    t0_const = 0.02
    f = Filter(t0_const, PERIOD)
    v0, a = np.array([1.0]), np.array([-2.0])
    f.output(v0)
    f.advance(v0)
    for k in range(1, 100):
        v, v_dot = f.output(a)
        np.testing.assert_allclose(v, a + (v0 - a) * math.exp(-(k - 1) * PERIOD / t0_const), atol=1e-12)
        np.testing.assert_allclose(v_dot, (a - v) / t0_const, atol=1e-12)
        f.advance(a)


# --------------------------------------------------------------------------- 2. RBF (11)


def test_centres_are_linspace_on_the_diagonal():
    c = diagonal_centres(60, -2.0, 2.0)
    assert c.shape == (60,)
    np.testing.assert_array_equal(c, np.linspace(-2.0, 2.0, 60))
    assert c[0] == -2.0 and c[-1] == 2.0


def test_rbf_features_match_direct_gaussians():
    rng = np.random.default_rng(11)
    c = diagonal_centres(60, -2.0, 2.0)
    for scale in (0.3, 1.0, 2.5):
        for _ in range(20):
            z = scale * rng.standard_normal(12)
            s = rbf_features(z, c, 3.0)
            expected = np.array([gaussian(z, cj, 3.0) for cj in c])
            # the direct form: exp(-|Z - c_j 1|^2 / eta^2), node by node
            direct = np.exp(-np.sum((z[None, :] - c[:, None] * np.ones(12)) ** 2, axis=1) / 9.0)
            np.testing.assert_allclose(s, expected, rtol=1e-12, atol=1e-300)
            np.testing.assert_allclose(s, direct, rtol=1e-12, atol=1e-300)
            assert s.shape == (60,)
            assert np.all(s > 0.0) and np.all(s <= 1.0 + 1e-12)
            # |Z - c 1|^2 is smallest at c = mean(Z): the peak is the centre nearest mean(Z)
            assert np.argmax(s) == np.argmin(np.abs(c - z.mean()))


def test_rbf_peak_for_z_on_the_diagonal():
    c = diagonal_centres(60, -2.0, 2.0)
    for value in (-2.5, -1.234, -0.01, 0.0, 0.5, 1.99, 3.0):
        s = rbf_features(value * np.ones(12), c, 3.0)
        nearest = np.argmin(np.abs(c - value))
        assert np.argmax(s) == nearest
        np.testing.assert_allclose(s[nearest], math.exp(-12 * (value - c[nearest]) ** 2 / 9.0), rtol=1e-12)
    for j in (0, 17, 59):  # exactly on a centre: s_j = 1
        s = rbf_features(c[j] * np.ones(12), c, 3.0)
        np.testing.assert_allclose(s[j], 1.0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(s, [gaussian(c[j] * np.ones(12), ck, 3.0) for ck in c], rtol=1e-12)


def test_rbf_features_never_exceed_one():
    c = diagonal_centres(60, -2.0, 2.0)
    worst = max(float(rbf_features(cj * np.ones(12), c, 3.0).max()) for cj in c)
    assert worst <= 1.0


# --------------------------------------------------------------------------- 3. adaptive law (25)


def test_adaptive_law_matches_printed_formula():
    rng = np.random.default_rng(25)
    w = rng.standard_normal((3, 60))
    s = rng.uniform(0.0, 1.0, 60)
    x2 = np.array([0.4, -0.7, 0.0])
    rate = adaptive_law(w, s, x2, 300.0, 0.02)
    for i in range(3):
        np.testing.assert_allclose(rate[i], [-300.0 * (s[j] * x2[i] + 0.02 * w[i, j]) for j in range(60)], rtol=1e-13)


def test_adaptive_law_moves_network_output_against_x2_err():
    rng = np.random.default_rng(3)
    c = diagonal_centres(60, -2.0, 2.0)
    s = rbf_features(0.5 * rng.standard_normal(12), c, 3.0)
    w = np.zeros((3, 60))
    x2 = np.array([0.2, -0.3, 0.0])
    out0 = w @ s
    for _ in range(20):
        w = w + PERIOD * adaptive_law(w, s, x2, 300.0, 0.02)
    out = w @ s
    assert out[0] < out0[0] - 1e-3  # x2~ > 0: W^T S decreases
    assert out[1] > out0[1] + 1e-3  # x2~ < 0: W^T S increases
    assert out[2] == 0.0  # x2~ = 0 and W = 0: nothing moves
    # one step from 0: exactly -h P |S|^2 x2~
    w1 = PERIOD * adaptive_law(np.zeros((3, 60)), s, x2, 300.0, 0.02)
    np.testing.assert_allclose(w1 @ s, -PERIOD * 300.0 * (s @ s) * x2, rtol=1e-13)
    # and tau_s (24) contains +W^T S: the network torque enters with a plus sign, so a
    # positive x2~ makes the network torque negative, opposing x2~
    args = (np.ones(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), np.full(3, 300.0))
    np.testing.assert_allclose(arhfpc_position_law(*args, out) - arhfpc_position_law(*args, np.zeros(3)), out)
    assert (arhfpc_position_law(*args, out) - arhfpc_position_law(*args, np.zeros(3)))[0] < 0


def test_adaptive_law_leakage_pulls_weights_to_zero():
    rng = np.random.default_rng(4)
    w = rng.standard_normal((3, 60))
    s = rng.uniform(0.0, 1.0, 60)
    w_next = w + PERIOD * adaptive_law(w, s, np.zeros(3), 300.0, 0.02)
    np.testing.assert_allclose(w_next, (1.0 - PERIOD * 300.0 * 0.02) * w, rtol=1e-14)
    norms = [np.linalg.norm(w)]
    for _ in range(100):
        w = w + PERIOD * adaptive_law(w, s, np.zeros(3), 300.0, 0.02)
        norms.append(np.linalg.norm(w))
    assert np.all(np.diff(norms) < 0)
    np.testing.assert_allclose(norms[-1], norms[0] * (1 - 0.006) ** 100, rtol=1e-12)
    # no leakage: nothing moves without x2~
    np.testing.assert_array_equal(adaptive_law(w, s, np.zeros(3), 300.0, 0.0), np.zeros((3, 60)))


# --------------------------------------------------------------------------- 4. ADS (26), D3

K0 = np.full(3, 2.0)
OMEGA = 0.01


def test_ads_stays_at_zero_without_saturation():
    theta = np.zeros(3)
    x2 = np.array([0.5, -0.2, 1.0])
    for _ in range(5000):
        theta = auxiliary_saturation_system(theta, x2, np.zeros(3), K0, OMEGA, PERIOD)
    np.testing.assert_array_equal(theta, np.zeros(3))


def test_ads_below_omega_moves_off_zero_along_dtau():
    dtau = np.array([-3.0, 1.0, 0.5])
    theta = auxiliary_saturation_system(np.zeros(3), np.array([0.1, 0.2, 0.3]), dtau, K0, OMEGA, PERIOD)
    assert np.linalg.norm(theta) > 0
    np.testing.assert_allclose(theta / np.linalg.norm(theta), dtau / np.linalg.norm(dtau), rtol=1e-14)
    np.testing.assert_allclose(theta, PERIOD * dtau / (1 + PERIOD * K0), rtol=1e-14)
    # below omega, not at 0: theta' = -K0 theta + dtau (the printed 0 is replaced, D3)
    theta0 = np.array([0.002, -0.001, 0.003])
    step = auxiliary_saturation_system(theta0, np.zeros(3), dtau, K0, OMEGA, 1e-8)
    np.testing.assert_allclose((step - theta0) / 1e-8, -K0 * theta0 + dtau, rtol=1e-6)


def test_ads_above_omega_follows_printed_law():
    theta = np.array([0.3, -0.2, 0.1])
    x2 = np.array([0.5, -1.0, 2.0])
    dtau = np.array([-1.5, 0.7, 0.0])
    excess = sum(abs(x2[i] * dtau[i]) for i in range(3)) + 0.5 * sum(d * d for d in dtau)
    printed = -K0 * theta - excess / float(theta @ theta) * theta + dtau
    h = 1e-8
    step = auxiliary_saturation_system(theta, x2, dtau, K0, OMEGA, h)
    np.testing.assert_allclose((step - theta) / h, printed, rtol=1e-6)
    # backward Euler at the real period (D19): theta_new (1 + h (K0 + excess/|theta_new|^2)) = theta + h dtau
    step = auxiliary_saturation_system(theta, x2, dtau, K0, OMEGA, PERIOD)
    assert np.linalg.norm(step) > OMEGA
    np.testing.assert_allclose(
        step * (1 + PERIOD * (K0 + excess / float(step @ step))), theta + PERIOD * dtau, rtol=1e-12
    )


def test_ads_huge_dtau_stays_finite_and_bounded():
    theta = np.array([0.1, 0.0, 0.0])
    dtau = np.full(3, 1e4)
    x2 = np.array([5.0, -5.0, 5.0])
    # forward Euler of the printed law would jump to about -1.5e6 here
    excess = float(np.sum(np.abs(x2 * dtau)) + 0.5 * dtau @ dtau)
    euler = theta + PERIOD * (-K0 * theta - excess / float(theta @ theta) * theta + dtau)
    assert np.linalg.norm(euler) > 1e5
    bound = np.linalg.norm(dtau) / K0[0] * (1 + PERIOD * K0[0]) + np.linalg.norm(theta)
    for k in range(2000):
        new = auxiliary_saturation_system(theta, x2, (-1) ** k * dtau, K0, OMEGA, PERIOD)
        assert np.all(np.isfinite(new))
        assert np.linalg.norm(new) <= np.linalg.norm(theta) + PERIOD * np.linalg.norm(dtau) + 1e-12
        assert np.linalg.norm(new) <= bound
        theta = new
    first = auxiliary_saturation_system(np.array([0.1, 0.0, 0.0]), x2, dtau, K0, OMEGA, PERIOD)
    assert np.linalg.norm(first) < 0.1  # the decay term dominates: it shrinks


def test_ads_reduces_saturation_excess_in_a_loop():
    """commanded = tau_nominal + Ka theta, applied = sat(commanded), dtau = applied - commanded."""
    tau_nominal = np.array([80.0, -70.0, 45.0])  # beyond [50, 50, 30] on every joint
    ka = np.ones(3)
    x2 = np.array([0.3, -0.2, 0.1])
    excess_without = np.abs(saturate(tau_nominal, LIMIT) - tau_nominal)
    theta = np.zeros(3)
    excess = []
    for _ in range(3000):
        commanded = tau_nominal + ka * theta
        applied = saturate(commanded, LIMIT)
        dtau = applied - commanded
        excess.append(np.abs(commanded - applied))
        theta = auxiliary_saturation_system(theta, x2, dtau, K0, OMEGA, PERIOD)
        assert np.all(np.isfinite(theta))
    excess = np.array(excess)
    np.testing.assert_array_equal(excess[0], excess_without)
    assert np.all(excess[1:] < excess_without)  # every tick after the first: less excess
    # theta points against the excess (each component with the sign of dtau)
    assert np.all(np.sign(theta) == np.sign(saturate(tau_nominal, LIMIT) - tau_nominal))
    # but (26) holds |theta| at omega: the reduction is Ka omega, not the excess itself
    np.testing.assert_allclose(excess_without - excess[1:].min(axis=0), np.abs(theta), rtol=1e-9)
    assert np.linalg.norm(theta) == pytest.approx(OMEGA, rel=1e-12)


@pytest.mark.parametrize("excess", [30.0, 800.0, 8000.0])
def test_ads_holds_theta_on_the_omega_sphere_whatever_the_excess(excess):
    """In continuous time, an excess |dtau| > 2 omega traps theta at |theta| = omega: the
    radial rate there is -K0 omega - E/omega + dtau . theta/omega < 0 with E >= |dtau|^2/2.
    The discrete law must do the same from the first tick on, with no jump to T |dtau| and
    no collapse after it (the linearly implicit step cycled between ~0 and T |dtau|)."""
    direction = np.array([1.0, -0.5, 0.2]) / np.linalg.norm([1.0, -0.5, 0.2])
    dtau, x2 = excess * direction, np.array([0.3, -0.2, 0.1])
    theta, norms = np.zeros(3), []
    for _ in range(1000):
        theta = auxiliary_saturation_system(theta, x2, dtau, K0, OMEGA, PERIOD)
        norms.append(np.linalg.norm(theta))
    np.testing.assert_allclose(norms, OMEGA, rtol=1e-12)
    np.testing.assert_allclose(theta / np.linalg.norm(theta), direction, rtol=1e-9)
    # the printed law's radial rate at |theta| = omega is negative: the sphere holds it
    e = np.sum(np.abs(x2 * dtau)) + 0.5 * dtau @ dtau
    radial = -K0[0] * OMEGA - e / OMEGA + dtau @ direction
    assert radial < 0


def test_ads_small_excess_settles_inside_the_ball_at_dtau_over_k0():
    dtau = np.array([1e-3, -2e-3, 5e-4])  # |dtau| / K0 < omega
    theta = np.zeros(3)
    for _ in range(20000):
        theta = auxiliary_saturation_system(theta, np.ones(3), dtau, K0, OMEGA, PERIOD)
    np.testing.assert_allclose(theta, dtau / K0, rtol=1e-9)


def test_ads_branches_by_hand():
    """Each case of the backward-Euler step written out, with |theta|^2 between omega^2 and
    omega (the outside law, although |theta|^2 < omega)."""
    x2 = np.array([0.5, -1.0, 2.0])
    # inside: theta_new = (theta + T dtau) / (1 + T K0), and |theta_new| < omega
    theta, dtau = np.array([0.003, 0.0, -0.002]), np.array([1.0, 0.5, -2.0])
    inside = (theta + PERIOD * dtau) / (1 + PERIOD * K0)
    assert np.linalg.norm(inside) < OMEGA
    np.testing.assert_allclose(auxiliary_saturation_system(theta, x2, dtau, K0, OMEGA, PERIOD), inside, rtol=1e-15)
    # outside, |theta|^2 = 0.0025 in (omega^2, omega): r solves (1 + T K0) r^2 - |b| r + T E = 0
    theta, dtau = np.array([0.03, -0.04, 0.0]), np.array([0.2, 0.1, -0.1])
    assert OMEGA**2 < theta @ theta < OMEGA
    b = theta + PERIOD * dtau
    e = sum(abs(x2[i] * dtau[i]) for i in range(3)) + 0.5 * sum(d * d for d in dtau)
    a = 1 + PERIOD * K0[0]
    r = (np.linalg.norm(b) + math.sqrt(np.linalg.norm(b) ** 2 - 4 * a * PERIOD * e)) / (2 * a)
    assert r > OMEGA
    np.testing.assert_allclose(
        auxiliary_saturation_system(theta, x2, dtau, K0, OMEGA, PERIOD), b / (a + PERIOD * e / r**2), rtol=1e-12
    )
    # on the sphere: neither law is consistent, theta_new = omega b / |b| (one K0)
    theta, dtau = np.zeros(3), np.array([40.0, -20.0, 10.0])
    b = PERIOD * dtau
    np.testing.assert_allclose(
        auxiliary_saturation_system(theta, x2, dtau, K0, OMEGA, PERIOD), OMEGA * b / np.linalg.norm(b), rtol=1e-12
    )


# --------------------------------------------------------------------------- 5. observers (31), D2

OBS_W = np.array([0.5, 2.0, 5.0, 0.5, 2.0, 5.0])  # rad/s, d_i = sin(w_i t)
OBS_L = np.array([1.0, 1.0, 1.0, 5.0, 5.0, 5.0])
# 5e-4 s: the largest error to the transfer functions is 0.0035 (MDO) and 0.0008 (standard), a
# margin of 5.7 to the 0.02 below (at 1e-4: 0.0007, 0.0002, in 5 times the steps); either observer
# made into the other fails its test (an error of at least 1 on every channel).
OBS_STEP = 5e-4
OBS_T = 18.0
OBS_SETTLE = 9.0  # s: e^(-9) of the L = 1 transient is left


class Observer:
    """The observer (31) (or the standard one) as the controller steps it, by hand around
    the package's functions: delta(0) = -N so that d^(0) = 0, then forward Euler."""

    def __init__(self, kind: int, gain: np.ndarray, period: float) -> None:
        self.kind, self.gain, self.period = kind, gain, period
        self.delta, self.estimate = None, None

    def disturbance_observer(self, q, x1_err_rate):
        n = observer_signal(self.kind, self.gain, q, x1_err_rate)
        if self.delta is None:
            self.delta = -n
        self.estimate = disturbance_observer(self.delta, n)
        return self.estimate

    def advance(self, x2, gamma, psi_tau):
        if self.kind == ObserverKind.mdo:
            rate = mdo_rate(self.gain, gamma, psi_tau, self.estimate)
        else:
            rate = standard_rate(self.gain, x2, self.estimate)
        self.delta = self.delta + self.period * rate


@pytest.fixture(scope="module")
def observer_run():
    """x1' = x2 + d, x2' = u with M0 = I, C0 = G0 = 0, x_d = 0 (Gamma = 0, Psi tau = u).

    Six independent channels (w, L) in one observer of size 6; u is a stable feedback plus
    a drive so that x2 is not trivial. The plant is stepped exactly for u held per step.
    """
    h, n = OBS_STEP, round(OBS_T / OBS_STEP)
    mdo = Observer(ObserverKind.mdo, OBS_L, h)
    std = Observer(ObserverKind.standard, OBS_L, h)
    x1, x2 = np.full(6, 0.2), np.zeros(6)
    x1_prev = None
    gamma = np.zeros(6)
    times, d_mdo, d_std = [], [], []
    for k in range(n):
        t = k * h
        u = np.cos(1.3 * t) - x1 - 2.0 * x2
        # x1~' as the controller forms it: finite difference of x1 minus x_d' (= 0); q' on tick 0
        x1_err_rate = x2.copy() if x1_prev is None else (x1 - x1_prev) / h
        est_m = mdo.disturbance_observer(x1, x1_err_rate)
        est_s = std.disturbance_observer(x1, x1_err_rate)
        if k == 0:
            np.testing.assert_array_equal(est_m, np.zeros(6))  # d^(0) = 0
            np.testing.assert_array_equal(est_s, np.zeros(6))
        if t >= OBS_SETTLE and k % 10 == 0:
            times.append(t)
            d_mdo.append(est_m.copy())
            d_std.append(est_s.copy())
        mdo.advance(x2, gamma, u)
        std.advance(x2, gamma, u)
        x1_prev = x1
        x1 = x1 + h * x2 + 0.5 * h * h * u + (np.cos(OBS_W * t) - np.cos(OBS_W * (t + h))) / OBS_W
        x2 = x2 + h * u
    return np.array(times), np.array(d_mdo), np.array(d_std)


def steady_state(h: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.abs(h) * np.sin(OBS_W * t[:, None] + np.angle(h))


def test_printed_mdo_follows_l_s_over_s_plus_l(observer_run):
    t, d_mdo, _ = observer_run
    s = 1j * OBS_W
    expected = steady_state(OBS_L * s / (s + OBS_L), t)
    err = np.abs(d_mdo - expected).max(axis=0)
    assert np.all(err < 0.02), err  # amplitude of d is 1
    # and it is not d itself (D2): at w = 0.5, L = 1, |H| = 0.45 and the phase leads by 63 deg
    d_true = np.sin(OBS_W * t[:, None])
    assert np.abs(d_mdo - d_true).max(axis=0)[0] > 0.5


def test_standard_observer_follows_l_over_s_plus_l(observer_run):
    t, _, d_std = observer_run
    s = 1j * OBS_W
    expected = steady_state(OBS_L / (s + OBS_L), t)
    err = np.abs(d_std - expected).max(axis=0)
    assert np.all(err < 0.02), err
    d_true = np.sin(OBS_W * t[:, None])
    assert np.abs(d_std - d_true).max(axis=0)[2] > 0.5  # w = 5, L = 1: |H| = 0.2
    assert np.abs(d_std - d_true).max(axis=0)[3] < 0.12  # w = 0.5, L = 5: |H - 1| = 0.1


def test_observer_signal_is_l_x1_rate_for_the_mdo_and_l_q_for_the_standard_one():
    gain, q, rate = np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.2, 0.3]), np.array([-1.0, 0.5, 2.0])
    np.testing.assert_array_equal(observer_signal(ObserverKind.mdo, gain, q, rate), gain * rate)
    np.testing.assert_array_equal(observer_signal(ObserverKind.standard, gain, q, rate), gain * q)


# --------------------------------------------------------------------------- 6. fuzzy gains (42)-(43)


def test_rule_tables_are_the_documented_ones():
    np.testing.assert_array_equal(P_KP * DKP_RULES, TABLE_DKP)
    np.testing.assert_array_equal(P_KI * DKI_RULES, TABLE_DKI)


@pytest.mark.parametrize("i, error", list(enumerate([-20.0, 0.0, 20.0])) + [(0, -1e6), (2, 1e6), (0, -20.0001)])
@pytest.mark.parametrize("j, rate", list(enumerate([-200.0, 0.0, 200.0])) + [(0, -1e6), (2, 1e6), (2, 250.0)])
def test_fuzzy_gains_at_rule_corners_equal_table(i, error, j, rate):
    dkp, dki = fuzzy_gains(error, rate, 20.0, 200.0, P_KP, P_KI)
    assert dkp == pytest.approx(TABLE_DKP[i, j], abs=1e-12)
    assert dki == pytest.approx(TABLE_DKI[i, j], abs=1e-12)


def test_fuzzy_gains_match_hand_inference_between_corners():
    rng = np.random.default_rng(43)
    for _ in range(200):
        e, r = rng.uniform(-30, 30), rng.uniform(-300, 300)
        dkp, dki = fuzzy_gains(e, r, 20.0, 200.0, P_KP, P_KI)
        hp, hi = hand_fuzzy(e, r)
        assert dkp == pytest.approx(hp, abs=1e-12)
        assert dki == pytest.approx(hi, abs=1e-12)
    # a worked point: e = -10 N (N 0.5, Z 0.5), rate 100 N/s (Z 0.5, P 0.5)
    assert fuzzy_gains(-10.0, 100.0, 20.0, 200.0, P_KP, P_KI) == pytest.approx(
        (0.25 * (5 + 0 + 0 + 0), 0.25 * (-2.5 + 0 + 2.5 + 2.5))
    )


def test_memberships_are_triangles_that_sum_to_one():
    for x in np.linspace(-50.0, 50.0, 1001):
        m = np.array(memberships(float(x), 20.0))
        assert np.all(m >= 0.0)
        assert m.sum() == pytest.approx(1.0, abs=1e-15)
        np.testing.assert_allclose(m, tri(float(x), 20.0), atol=1e-15)
    np.testing.assert_allclose(memberships(10.0, 20.0), [0.0, 0.5, 0.5])
    np.testing.assert_allclose(memberships(-5.0, 20.0), [0.25, 0.75, 0.0])


def test_fuzzy_gains_are_continuous():
    errors = np.linspace(-40.0, 40.0, 161)  # 0.5 N steps, the kinks at 0 and +-20 on the grid
    rates = np.linspace(-400.0, 400.0, 161)  # 5 N/s steps
    grid = np.array([[fuzzy_gains(e, r, 20.0, 200.0, P_KP, P_KI) for r in rates] for e in errors])
    de, dr = errors[1] - errors[0], rates[1] - rates[0]
    for k, step in enumerate((P_KP, P_KI)):
        # out = sum_ij mu_i nu_j r_ij: |d out / d e| <= (max r - min r) step / 20 N, same for the rate
        lip_e, lip_r = 2.0 * step / 20.0, 2.0 * step / 200.0
        assert np.abs(np.diff(grid[:, :, k], axis=0)).max() <= lip_e * de + 1e-12
        assert np.abs(np.diff(grid[:, :, k], axis=1)).max() <= lip_r * dr + 1e-12
        assert np.abs(grid[:, :, k]).max() <= step + 1e-12


def test_fuzzy_pi_loop_schedules_gains_from_error_and_rate():
    ctrl = build("arhfpc-paper")  # Kp0 = 10, Ki0 = 5 (Table 1)
    par, st = ctrl.params, ctrl.state
    f1 = force_command(par, st, 12.0, LAMBDA_D)  # e = -8 N, rate 0 on the first tick
    dkp, dki = hand_fuzzy(-8.0, 0.0)
    assert (st.force[KP], st.force[KI]) == pytest.approx((10.0 + dkp, 5.0 + dki))
    assert f1 == pytest.approx(-(10.0 + dkp) * -8.0)  # pushes into the wall (D4)
    force_advance(par, st, False)
    f2 = force_command(par, st, 12.1, LAMBDA_D)  # e = -7.9 N, rate +100 N/s
    dkp, dki = hand_fuzzy(-7.9, 100.0)
    assert (st.force[KP], st.force[KI]) == pytest.approx((10.0 + dkp, 5.0 + dki))
    assert f2 == pytest.approx(-((10.0 + dkp) * -7.9 + (5.0 + dki) * (-8.0 * PERIOD)))


# --------------------------------------------------------------------------- 7. no plant truth


def find_mjdata(obj, path=(), seen=None, found=None):
    """Paths of every mujoco.MjData reachable from obj through attributes and containers."""
    seen = set() if seen is None else seen
    found = [] if found is None else found
    if id(obj) in seen:
        return found
    seen.add(id(obj))
    if isinstance(obj, mujoco.MjData):
        found.append(path)
        return found
    if isinstance(obj, (mujoco.MjModel, np.ndarray, str, bytes, int, float, bool, type(None))):
        return found
    if isinstance(obj, dict):
        items = obj.items()
    elif isinstance(obj, (list, tuple, set, frozenset)):
        items = enumerate(obj)
    elif hasattr(obj, "__dict__"):
        items = vars(obj).items()
    else:
        return found
    for key, value in items:
        find_mjdata(value, path + (str(key),), seen, found)
    return found


@pytest.fixture
def no_plant(monkeypatch):
    def refuse(self, *args, **kwargs):
        raise AssertionError("a Plant was constructed")

    monkeypatch.setattr(plant_module.Plant, "__init__", refuse)


@pytest.mark.parametrize("case", list(CONTROLLER_CASES))
def test_controllers_run_from_measurement_and_reference_only(case, kinematics, no_plant):
    inputs = hand_inputs(kinematics, 100)
    copies = [(m.q.copy(), m.qd.copy(), r.q.copy(), r.qd.copy(), r.qdd.copy(), r.tcp.copy()) for m, r in inputs]
    ctrl_a, ctrl_b = build(case), build(case)
    tau_a, int_a = drive(ctrl_a, inputs)
    for (m, r), arrays in zip(inputs, copies, strict=False):  # the inputs are read, never written
        for got, kept in zip((m.q, m.qd, r.q, r.qd, r.qdd, r.tcp), arrays, strict=False):
            np.testing.assert_array_equal(got, kept)
    tau_b, int_b = drive(ctrl_b, inputs)
    assert tau_a.shape == (100, 3)
    assert np.all(np.isfinite(tau_a)) and np.all(np.isfinite(int_a))
    assert int_a.shape[1] == ctrl_a.internals_size
    np.testing.assert_array_equal(tau_a, tau_b)  # deterministic
    np.testing.assert_array_equal(int_a, int_b)
    assert np.ptp(tau_a, axis=0).min() > 0  # the torque follows the inputs
    paths = find_mjdata(ctrl_a)
    assert paths, "the walker must at least find the nominal model's MjData"
    assert all(p[0] == "nominal" for p in paths), paths


def controller_sources() -> list[Path]:
    return sorted(Path(controllers_pkg.__file__).parent.rglob("*.py"))


def test_controller_sources_do_not_touch_the_plant():
    files = controller_sources() + [
        Path(nominal_module.__file__),
        Path(nominal_module.__file__).with_name("nominal.py"),
    ]
    assert len(files) >= 14
    for path in files:
        text = path.read_text()
        assert "Plant(" not in text, path
        assert ".data." not in text, path
        assert "truth" not in text, path
        for node in ast.walk(ast.parse(text)):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            for name in names:
                assert not name.startswith(("puma_contact.plant", "puma_contact.experiment")), (path, name)


# --------------------------------------------------------------------------- 8. reset()


@pytest.mark.parametrize("case", list(CONTROLLER_CASES))
def test_reset_gives_bit_identical_rerun(case, kinematics):
    inputs = hand_inputs(kinematics, 50, seed=8)
    ctrl = build(case)
    tau_1, int_1 = drive(ctrl, inputs)
    if ctrl.name == "arhfpc":  # the states really moved
        assert np.abs(ctrl.state.weights).max() > 0 and np.abs(ctrl.state.delta).max() > 0
    assert ctrl.state.force[INTEGRAL] != 0.0
    ctrl.reset()
    tau_2, int_2 = drive(ctrl, inputs)
    np.testing.assert_array_equal(tau_1, tau_2)
    np.testing.assert_array_equal(int_1, int_2)
    # a reset in the middle of a different history too
    drive(ctrl, hand_inputs(kinematics, 30, seed=99))
    ctrl.reset()
    tau_3, _ = drive(ctrl, inputs)
    np.testing.assert_array_equal(tau_1, tau_3)


# --------------------------------------------------------------------------- 9. position laws


def two_ticks(kinematics):
    """Two hand-made ticks one control period apart."""
    q_d0 = Q_CENTRE + np.array([0.05, -0.02, 0.03])
    qd_d0, qdd_d0 = np.array([0.2, -0.1, 0.15]), np.array([-0.3, 0.4, 0.1])
    q_d1 = q_d0 + PERIOD * qd_d0
    qd_d1, qdd_d1 = qd_d0 + PERIOD * qdd_d0, qdd_d0 + np.array([0.01, -0.02, 0.0])
    q0 = q_d0 + np.array([0.001, -0.0008, 0.001])
    qd0, qd1 = qd_d0 + np.array([0.05, -0.02, -0.05]), qd_d0 + np.array([0.04, -0.01, -0.03])
    q1 = q0 + PERIOD * qd0 + np.array([2e-7, -3e-7, 1e-7])
    m0, m1 = Measurement(0.0, q0, qd0, 14.0), Measurement(PERIOD, q1, qd1, 14.3)
    r0 = Reference(q_d0, qd_d0, qdd_d0, kinematics.tcp(q_d0), LAMBDA_D)
    r1 = Reference(q_d1, qd_d1, qdd_d1, kinematics.tcp(q_d1), LAMBDA_D)
    return (m0, r0), (m1, r1)


S1_HAND = np.diag([1.0, 1.0, 0.0])


def hand_x1_err(hybrid, kinematics, nom, meas, ref):
    """x1~ of section 6: q - q_d (literal) or J^-1 S1 (p(q) - p_d) (projected, plate_sweep)."""
    if hybrid == "literal":
        return meas.q - ref.q
    nom.update(meas.q, meas.qd)
    return np.linalg.solve(nom.jac, S1_HAND @ (kinematics.tcp(meas.q) - ref.tcp))


def baseline_tick1(case, hybrid, kinematics):
    (m0, r0), (m1, r1) = two_ticks(kinematics)
    ctrl = build(case, hybrid=hybrid)
    tau0 = ctrl.compute(m0, r0)
    ctrl.advance(saturate(tau0, LIMIT))
    tau1 = ctrl.compute(m1, r1)
    nom = ctrl.nominal  # now at the state of tick 1
    x1 = hand_x1_err(hybrid, kinematics, NominalModel(), m1, r1)
    x1_rate = (m1.q - m0.q) / PERIOD - r1.qd
    np.testing.assert_allclose(ctrl.state.x1_err, x1, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ctrl.state.x1_err_rate, x1_rate, rtol=1e-9, atol=1e-12)
    # fixed-gain PI force loop: Kp0 = 10, Ki0 = 5, F_z = -(Kp e + Ki int e), tau_lambda = J^T (0, 0, F_z)
    e0, e1 = m0.force - LAMBDA_D, m1.force - LAMBDA_D
    f_z = -(10.0 * e1 + 5.0 * e0 * PERIOD)
    force_torque = nom.jac.T @ np.array([0.0, 0.0, f_z])
    return ctrl, tau1, m1, r1, x1, x1_rate, force_torque


@pytest.mark.parametrize("hybrid", ["literal", "projected"])
def test_pd_law_61(hybrid, kinematics):
    ctrl, tau1, _m1, _r1, x1, x1_rate, force_torque = baseline_tick1("pd", hybrid, kinematics)
    expected = -200.0 * x1 - 150.0 * x1_rate
    np.testing.assert_allclose(ctrl.state.tau_cmd, expected, rtol=1e-9)
    np.testing.assert_allclose(tau1, expected + force_torque, rtol=1e-9)


@pytest.mark.parametrize("hybrid", ["literal", "projected"])
def test_smc_law_62_read_with_ks1(hybrid, kinematics):
    ctrl, tau1, m1, r1, x1, x1_rate, force_torque = baseline_tick1("smc", hybrid, kinematics)
    nom = ctrl.nominal
    ks1, ks2 = 10.0 * np.eye(3), 15.0 * np.eye(3)
    s = x1_rate + ks1 @ x1
    expected = nom.M @ (r1.qdd - ks1 @ x1_rate) + nom.coriolis(m1.qd - s) + nom.G - ks2 @ np.sign(s)
    assert np.all(s != 0)
    np.testing.assert_allclose(tau1, expected + force_torque, rtol=1e-9)
    np.testing.assert_allclose(ctrl.state.s, s, rtol=1e-9)


@pytest.mark.parametrize("hybrid", ["literal", "projected"])
def test_backstepping_law_63(hybrid, kinematics):
    ctrl, tau1, m1, r1, x1, _x1_rate, force_torque = baseline_tick1("backstepping", hybrid, kinematics)
    nom = ctrl.nominal
    kb1, kb2, eye = 50.0 * np.eye(3), 45.0 * np.eye(3), np.eye(3)
    x2, qd_d = m1.qd, r1.qd
    c_x2 = nom.coriolis(x2)  # C(q, q') x2 with x2 = q'
    expected = (
        nom.M @ r1.qdd
        + c_x2
        - kb2 @ x2
        - nom.M @ kb1 @ x2
        + nom.G
        - (kb1 @ kb2 + eye) @ x1
        + (nom.M @ kb1 + kb2) @ qd_d
    )
    np.testing.assert_allclose(tau1, expected + force_torque, rtol=1e-9)


def test_nominal_coriolis_is_the_christoffel_matrix():
    """C0(q, q') v of section 7 step 5 against C from the Christoffel symbols of M(q)."""
    nom, ref = NominalModel(), NominalModel()
    rng = np.random.default_rng(5)
    for _ in range(3):
        q = Q_CENTRE + 0.3 * rng.standard_normal(3)
        qd, v = rng.standard_normal(3), rng.standard_normal(3)
        c = christoffel_coriolis(ref, q, qd)
        nom.update(q, qd)
        np.testing.assert_allclose(nom.coriolis(v), c @ v, rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(nom.coriolis_qd(), c @ qd, rtol=1e-6, atol=1e-8)
    # the uncertainty scaling (7): C0 = 0.5 C, M0 = 0.6 M, G0 = 0.8 G
    scaled = NominalModel(0.4, 0.5, 0.2)
    scaled.update(q, qd)
    nom.update(q, qd)
    np.testing.assert_allclose(scaled.coriolis(v), 0.5 * nom.coriolis(v), rtol=1e-12)
    np.testing.assert_allclose(scaled.M, 0.6 * nom.M, rtol=1e-12)
    np.testing.assert_allclose(scaled.G, 0.8 * nom.G, rtol=1e-12)


@pytest.mark.parametrize("hybrid", ["literal", "projected"])
def test_arhfpc_ticks_by_hand(hybrid, kinematics):
    """Steps 1-9 of section 7 written out for ticks 0 and 1 (paper preset, MDO), and the
    filter state at tick 2."""
    (m0, r0), (m1, r1) = two_ticks(kinematics)
    ctrl = build("arhfpc-paper", hybrid=hybrid)
    k1, k2 = np.diag([300.0, 300.0, 200.0]), np.diag([300.0, 300.0, 200.0])
    L, t0_const, p_gain = np.eye(3), 0.01, 300.0
    centres = np.linspace(-2.0, 2.0, 60)
    nom = NominalModel()

    def features(z):
        return np.array([gaussian(z, c, 3.0) for c in centres])

    # tick 0: d^ = 0, v = alpha, v' = 0, W = 0, theta = 0
    x1_0 = hand_x1_err(hybrid, kinematics, nom, m0, r0)
    x1r_0 = m0.qd - r0.qd
    alpha0 = -k1 @ x1_0 + r0.qd
    x2e0 = m0.qd - alpha0
    s0 = features(np.concatenate([m0.q, m0.qd, alpha0, np.zeros(3)]))
    nom.update(m0.q, m0.qd)
    m_0, g_0, jac_0, c_0 = nom.M.copy(), nom.G.copy(), nom.jac.copy(), nom.coriolis(alpha0)
    cqd_0 = nom.coriolis_qd()
    tau_s0 = c_0 + g_0 - x1_0 - k2 @ x2e0
    e0 = m0.force - LAMBDA_D
    dkp0, _ = hand_fuzzy(e0, 0.0)
    total0 = tau_s0 + jac_0.T @ np.array([0.0, 0.0, -(10.0 + dkp0) * e0])
    got0 = ctrl.compute(m0, r0)
    np.testing.assert_allclose(got0, total0, rtol=1e-9)
    applied0 = saturate(got0, LIMIT)
    assert np.any(applied0 != got0), "tick 0 should saturate so that the ADS moves"
    ctrl.advance(applied0)

    # the states after tick 0
    dtau0 = applied0 - total0
    # D3 from theta = 0, D19: inside the omega ball if T dtau / (1 + T K0) is, else on its
    # sphere (from 0 the outside law has no solution: |b|^2 < 4 (1 + T K0) T E)
    theta1 = PERIOD * dtau0 / (1.0 + PERIOD * 2.0)
    if np.linalg.norm(theta1) >= 0.01:
        theta1 = 0.01 * dtau0 / np.linalg.norm(dtau0)
    w1 = -PERIOD * p_gain * np.outer(x2e0, s0)
    m_inv = np.linalg.inv(m_0)
    gamma0 = -m_inv @ (cqd_0 + g_0) - r0.qdd
    psi_tau0 = m_inv @ (applied0 + jac_0.T @ np.array([0.0, 0.0, -m0.force]))  # D8
    delta1 = -L @ x1r_0 + PERIOD * (-L @ (gamma0 + psi_tau0) - L @ np.zeros(3))
    np.testing.assert_allclose(ctrl.state.theta, theta1, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(ctrl.state.weights, w1, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(ctrl.state.delta, delta1, rtol=1e-9, atol=1e-12)

    # tick 1
    x1_1 = hand_x1_err(hybrid, kinematics, nom, m1, r1)
    x1r_1 = (m1.q - m0.q) / PERIOD - r1.qd
    d_hat1 = delta1 + L @ x1r_1
    alpha1 = -k1 @ x1_1 + r1.qd - d_hat1
    v1 = alpha0  # v1 = alpha0 + (v0 - alpha0) e^(-T/T0), v0 = alpha0
    v_dot1 = (alpha1 - v1) / t0_const
    x2e1 = m1.qd - v1
    s1 = features(np.concatenate([m1.q, m1.qd, v1, v_dot1]))
    nom.update(m1.q, m1.qd)
    network = w1 @ s1
    assert np.abs(network).max() > 1e-2, "the network term should take part"
    tau_s1 = nom.coriolis(v1) + nom.G + nom.M @ v_dot1 - x1_1 - k2 @ x2e1 + network
    e1 = m1.force - LAMBDA_D
    dkp1, dki1 = hand_fuzzy(e1, (e1 - e0) / PERIOD)
    f_z1 = -((10.0 + dkp1) * e1 + (5.0 + dki1) * e0 * PERIOD)
    total1 = tau_s1 + np.eye(3) @ theta1 + nom.jac.T @ np.array([0.0, 0.0, f_z1])
    got1 = ctrl.compute(m1, r1)
    np.testing.assert_allclose(got1, total1, rtol=1e-9)
    np.testing.assert_allclose(ctrl.state.d_hat, d_hat1, rtol=1e-9)
    np.testing.assert_allclose(ctrl.state.v, v1, rtol=1e-12)
    np.testing.assert_allclose(ctrl.state.x2_err, x2e1, rtol=1e-9)

    # tick 2: the filter has stepped exactly on alpha1, v2 = alpha1 + (v1 - alpha1) e^(-T/T0)
    ctrl.advance(saturate(got1, LIMIT))
    m2 = Measurement(2 * PERIOD, m1.q + PERIOD * m1.qd, m1.qd, m1.force)
    r2 = Reference(r1.q + PERIOD * r1.qd, r1.qd, r1.qdd, kinematics.tcp(r1.q + PERIOD * r1.qd), LAMBDA_D)
    ctrl.compute(m2, r2)
    np.testing.assert_allclose(ctrl.state.v, alpha1 + (v1 - alpha1) * math.exp(-PERIOD / t0_const), rtol=1e-12)
