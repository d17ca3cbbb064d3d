"""Tests for the deviations from the paper as printed that are not covered elsewhere
(docs/paper-deviations.md lists every deviation with its test)."""

from __future__ import annotations

import numpy as np
import pytest

from puma_contact.control import CONTROLLERS
from puma_contact.control.parts.force import pi_force
from puma_contact.control.parts.hybrid import position_error
from puma_contact.experiment.loop import Experiment
from puma_contact.interfaces import Measurement
from puma_contact.robot.nominal import NominalModel
from puma_contact.settings import control_settings, resolve
from puma_contact.tasks.tasks import Reference

QUIET = {"d_scale": 0.0, "tau_d_scale": 0.0, "duration": 4.0, "controller": "pd"}


def test_d1_projected_error_has_no_z_component():
    rng = np.random.default_rng(1)
    nom = NominalModel()
    for _ in range(20):
        q = np.array([0.3, -0.4, 0.4]) + 0.2 * rng.standard_normal(3)
        nom.update(q, np.zeros(3))
        q_d = q + 0.05 * rng.standard_normal(3)
        tcp_d = nom.tcp + 0.05 * rng.standard_normal(3)
        cart = position_error(False, True, q, q_d, nom.tcp, tcp_d, nom.jac)
        assert (nom.jac @ cart)[2] == pytest.approx(0.0, abs=1e-12)
        assert (nom.jac @ cart)[:2] == pytest.approx((nom.tcp - tcp_d)[:2], abs=1e-12)
        joint = position_error(False, False, q, q_d, nom.tcp, tcp_d, nom.jac)
        assert (nom.jac @ joint)[2] == pytest.approx(0.0, abs=1e-12)
        assert np.array_equal(position_error(True, True, q, q_d, nom.tcp, tcp_d, nom.jac), q - q_d)


def _late_force(hybrid: str) -> float:
    # The task believes the wall is softer than it is, so its desired height is 0.2 m too high.
    exp = Experiment(resolve(overrides=dict(QUIET, hybrid=hybrid, k_e_nominal=50.0)))
    a = exp.simulate().arrays()
    return float(np.mean(a["force"][a["t"] > 3.0]))


def test_d1_literal_position_loop_fights_the_wall():
    """With a desired path off the plate, the literal form's position loop, not the force
    loop, decides the force; the projected form still holds 20 N."""
    projected, literal = _late_force("projected"), _late_force("literal")
    assert abs(projected - 20.0) < 1.0
    assert abs(literal - 20.0) > 3.0  # about 4.6 N off with the default (undamped) plate


def test_d4_force_loop_pushes_harder_when_pressing_too_little():
    assert pi_force(error=-5.0, integral=0.0, kp=10.0, ki=5.0) > 0  # too little: push into the wall (+z)
    assert pi_force(error=+5.0, integral=0.0, kp=10.0, ki=5.0) < 0
    assert pi_force(error=0.0, integral=-1.0, kp=10.0, ki=5.0) > 0


def test_d8_observer_takes_a_static_push_for_no_disturbance():
    """Arm at rest pressing 20 N, torque = G + J^T (0, 0, 20): d^ stays at 0 (D8).

    Without the contact-force term in Psi tau the same data would read as a disturbance.
    """
    s = resolve(overrides={"controller": "arhfpc", "d_scale": 0.0})
    ctrl = CONTROLLERS["arhfpc"](control_settings(s))
    ctrl.reset()
    q = np.array([0.0, -0.03, 0.03])
    nom = NominalModel()
    nom.update(q, np.zeros(3))
    holding = nom.G + 20.0 * nom.jac[2]
    ref = Reference(q, np.zeros(3), np.zeros(3), nom.tcp, 20.0)
    for k in range(500):
        ctrl.compute(Measurement(k * 1e-3, q, np.zeros(3), 20.0), ref)
        ctrl.advance(holding)
    assert np.abs(ctrl.state.d_hat).max() < 1e-9
    m_inv = np.linalg.inv(nom.M)
    # The term D8 adds is large: M0^-1 J^T (0, 0, 20) is several rad/s^2.
    assert np.abs(m_inv @ (20.0 * nom.jac[2])).max() > 1.0


def test_d16_contact_preset_changes_only_the_documented_gains():
    """`paper` is Table 1 and the default; `contact` differs in Kp0, K1 and K2 only."""
    from puma_contact.settings import flatten

    table1 = flatten(resolve())
    contact = flatten(resolve(overrides={"preset": "contact"}))
    assert resolve()["preset"] == "paper"
    assert (table1["arhfpc.k1"], table1["arhfpc.k2"], table1["arhfpc.kp0"]) == (
        [300.0, 300.0, 200.0],
        [300.0, 300.0, 200.0],
        10.0,
    )
    changed = {k for k in table1 if k.startswith("arhfpc.") and table1[k] != contact[k]}
    assert changed == {"arhfpc.kp0", "arhfpc.k1", "arhfpc.k2"}
    assert contact["arhfpc.kp0"] == 100.0


def test_d25_the_paper_joint_path_passes_near_singular_jacobians():
    """D25: along (64) the translational TCP Jacobian that P = J^-1 S1 J inverts is badly
    conditioned on a tenth of the path (tools/projected_paper_sim.py prints the numbers)."""
    from puma_contact.tasks.tasks import make_task

    s = resolve(config="paper_sim", overrides={"hybrid": "projected"})
    task, nominal = make_task(s), NominalModel(motor_inertia=False)
    cond = []
    for t in np.arange(0.0, s["duration"], 0.01):
        ref = task.reference(float(t))
        nominal.update(ref.q, ref.qd)
        cond.append(np.linalg.cond(nominal.jac))
    cond = np.array(cond)
    assert np.median(cond) < 20.0  # mostly well posed ...
    assert np.mean(cond > 50.0) > 0.05 and cond.max() > 1000.0  # ... but not everywhere
