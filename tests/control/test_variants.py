"""The documented variants beside the paper's printed forms: saturation = scaled, ARHFPC's
rbf_inputs = normalised, and force_pi.anti_windup = clamp | conditional (D20, D21, D23)."""

from __future__ import annotations

import numpy as np
import pytest

from puma_contact.control.parts.force import integrate_error
from puma_contact.control.parts.saturation import scale_to_limits
from puma_contact.control.state import rbf_input_scale
from puma_contact.experiment.loop import Experiment
from puma_contact.interfaces import AntiWindup
from puma_contact.settings import control_settings, resolve

LIMIT = np.array([50.0, 50.0, 30.0])


def run(**overrides):
    return Experiment(resolve(overrides={"duration": 1.0, **overrides})).simulate()


def test_scaled_saturation_keeps_the_direction_by_hand():
    tau = np.array([100.0, -20.0, 45.0])  # joint 1 is twice its limit, joint 3 1.5 times
    np.testing.assert_allclose(scale_to_limits(tau, LIMIT), tau * 0.5)
    inside = np.array([10.0, -49.0, 29.0])
    np.testing.assert_array_equal(scale_to_limits(inside, LIMIT), inside)


def test_scaled_saturation_in_the_loop():
    a = run(controller="pd", saturation="scaled").arrays()
    cmd, tau = a["tau_cmd"], a["tau"]
    ratio = np.minimum(1.0, (LIMIT / np.maximum(np.abs(cmd), 1e-300)).min(axis=1))
    np.testing.assert_allclose(tau, cmd * ratio[:, None], rtol=1e-12, atol=1e-12)
    saturated = ratio < 1.0
    assert saturated.mean() > 0.05  # the check is not vacuous
    at_limit = np.isclose(np.abs(tau[saturated]), LIMIT).any(axis=1)
    assert at_limit.all()  # the worst joint sits on its limit, the others below theirs
    # and per joint (9), the default, clips each joint on its own instead
    b = run(controller="pd").arrays()
    np.testing.assert_array_equal(b["tau"], np.clip(b["tau_cmd"], -LIMIT, LIMIT))


def test_normalised_rbf_inputs_wake_the_network_at_the_papers_disturbance():
    """Raw inputs (v' of hundreds of rad/s^2 against centres within +-2) leave every basis
    value at 0 at d_scale 1; with each input scaled by its stated range they are not."""
    raw = run(controller="arhfpc").arrays()
    normalised = run(controller="arhfpc", **{"arhfpc.rbf_inputs": "normalised"}).arrays()
    assert np.median(raw["basis_max"]) < 1e-12
    assert np.abs(raw["network"]).max() < 1e-9
    assert np.median(normalised["basis_max"]) > 1e-3
    assert np.abs(normalised["network"]).max() > 1e-3


def test_rbf_input_scale_maps_the_stated_range_to_the_outer_centre():
    p = control_settings(resolve(overrides={"arhfpc.rbf_inputs": "normalised"})).arhfpc
    scale = rbf_input_scale(p)
    np.testing.assert_allclose(scale, np.repeat(2.0 / np.array([3.0, 6.0, 200.0, 1000.0]), 3))
    np.testing.assert_array_equal(rbf_input_scale(control_settings(resolve()).arhfpc), np.ones(12))


def test_integrate_error_by_hand():
    assert integrate_error(1.0, -2.0, 0.5, AntiWindup.none, 1.5, True) == 0.0
    assert integrate_error(1.0, 2.0, 0.5, AntiWindup.clamp, 1.5, False) == 1.5
    assert integrate_error(-1.0, -2.0, 0.5, AntiWindup.clamp, 1.5, False) == -1.5
    assert integrate_error(1.0, 2.0, 0.5, AntiWindup.conditional, 1.5, True) == 1.0
    assert integrate_error(1.0, 2.0, 0.5, AntiWindup.conditional, 1.5, False) == 2.0


@pytest.mark.parametrize("controller", ["pd", "smc"])
def test_anti_windup_variants_in_a_run_that_loses_contact(controller):
    """At d_scale 1 the plate is lost: without anti-windup the integral runs away."""
    overrides = {"controller": controller, "duration": 2.0}
    none = run(**overrides).arrays()
    clamp = run(**overrides, **{"force_pi.anti_windup": "clamp"}).arrays()
    cond = run(**overrides, **{"force_pi.anti_windup": "conditional"}).arrays()
    assert (none["force"][none["t"] > 0.5] <= 0).mean() > 0.2  # contact is lost for a while
    assert np.abs(none["force_integral"]).max() > 4.0
    assert np.abs(clamp["force_integral"]).max() <= 4.0 + 1e-12
    assert np.isclose(np.abs(clamp["force_integral"]), 4.0).any()
    # conditional: the integral (recorded after each tick) moves only on ticks in contact
    # and not saturated, by that tick's error times the period
    step = np.diff(cond["force_integral"])
    held = (cond["force"] <= 0) | (cond["tau"] != cond["tau_cmd"]).any(axis=1)
    held, error = held[1:], (cond["force"] - cond["force_d"])[1:]
    assert held.any() and (~held).any()
    np.testing.assert_array_equal(step[held], 0.0)
    np.testing.assert_allclose(step[~held], 1e-3 * error[~held], rtol=1e-9, atol=1e-15)
