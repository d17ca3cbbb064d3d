"""The plant with known answers: seeded disturbance phases and torque limits beyond the MJCF's.

The disturbance formulas are written out here from EXPERIMENT.md section 3, not imported."""

from __future__ import annotations

import numpy as np
import pytest

from puma_contact.experiment.loop import Experiment
from puma_contact.plant.plant import Plant
from puma_contact.settings import plant_settings, resolve

COMMON_PERIOD = 4 * np.pi  # 2.5, 3.5 and 4.5 rad/s repeat together every 2 pi / 0.5 s


def d_formula(t: np.ndarray) -> np.ndarray:
    """(65): [cos 2.5t - 2 cos 3.5t, 2 cos 3.5t - sin 2.5t, sin 2.5t + 2 cos 3.5t], rad/s."""
    return np.column_stack(
        [
            np.cos(2.5 * t) - 2 * np.cos(3.5 * t),
            2 * np.cos(3.5 * t) - np.sin(2.5 * t),
            np.sin(2.5 * t) + 2 * np.cos(3.5 * t),
        ]
    )


def d_integral(t: np.ndarray) -> np.ndarray:
    """An antiderivative of (65), worked out by hand."""
    return np.column_stack(
        [
            np.sin(2.5 * t) / 2.5 - 2 * np.sin(3.5 * t) / 3.5,
            2 * np.sin(3.5 * t) / 3.5 + np.cos(2.5 * t) / 2.5,
            -np.cos(2.5 * t) / 2.5 + 2 * np.sin(3.5 * t) / 3.5,
        ]
    )


def tau_d_formula(t: np.ndarray, amplitude: float) -> np.ndarray:
    """(66)/(67): A [cos 4.5t, sin 3.5t, sin 4.5t], N m."""
    return amplitude * np.column_stack([np.cos(4.5 * t), np.sin(3.5 * t), np.sin(4.5 * t)])


def seeded_shifts(seed: int) -> tuple[float, float]:
    """The documented phases of a repeat: (shift of d, shift of tau_d), uniform over the common period."""
    shift_d, shift_tau = np.random.default_rng(seed).uniform(0.0, COMMON_PERIOD, size=2)
    return float(shift_d), float(shift_tau)


@pytest.fixture  # per test: mutmut runs a mutant only under the tests that called its code
def seeded_run():
    settings = resolve(
        2, {"controller": "pd", "duration": 0.3, "disturbance_seed": 3, "d_scale": 0.5, "tau_d_scale": 2.0}
    )
    result = Experiment(settings).simulate()
    assert result.status == "completed"
    return settings, result.arrays()


def test_seeded_d_and_tau_d_are_the_formulas_at_shifted_times(seeded_run):
    _, a = seeded_run
    shift_d, shift_tau = seeded_shifts(3)
    assert shift_d > 0.1 and shift_tau > 0.1 and abs(shift_d - shift_tau) > 0.1
    t = a["t"]
    np.testing.assert_allclose(a["d"], 0.5 * d_formula(t + shift_d), rtol=0, atol=1e-12)
    np.testing.assert_allclose(a["tau_d"], tau_d_formula(t + shift_tau, 5.0 * 2.0), rtol=0, atol=1e-12)


def test_seeded_slip_is_the_integral_of_d_over_each_shifted_step(seeded_run):
    settings, a = seeded_run
    dt = settings["dt"]
    shift_d, _ = seeded_shifts(3)
    t, q, qd = a["t"], a["q"], a["qd"]
    # Euler: q(k+1) = q(k) + dt q'(k+1) + slip over step k.
    slip = q[1:] - q[:-1] - dt * qd[1:]
    expected = 0.5 * (d_integral(t[1:] + shift_d) - d_integral(t[:-1] + shift_d))
    np.testing.assert_allclose(slip, expected, rtol=0, atol=1e-12)


def test_seed_zero_is_the_paper_phase():
    settings = resolve(1, {"controller": "pd", "duration": 0.05})
    a = Experiment(settings).simulate().arrays()
    np.testing.assert_allclose(a["d"], d_formula(a["t"]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(a["tau_d"], tau_d_formula(a["t"], 1.5), rtol=0, atol=1e-12)


LIMIT = [80.0, 90.0, 40.0]  # beyond the MJCF's own ctrlrange [50, 50, 30]


def test_torque_limits_above_the_mjcf_set_the_ctrlrange_and_the_applied_force():
    plant = Plant(plant_settings(resolve(overrides={"torque_limit": LIMIT})))
    np.testing.assert_array_equal(plant.model.actuator_ctrlrange[:3], [[-80, 80], [-90, 90], [-40, 40]])
    plant.reset(np.zeros(3))
    for torque, applied in (([70.0, -85.0, 35.0], [70.0, -85.0, 35.0]), ([200.0, -200.0, 200.0], [80.0, -90.0, 40.0])):
        plant.actuate(np.array(torque))
        plant.step()
        np.testing.assert_array_equal(plant.data.actuator_force[:3], applied)


def test_a_run_with_raised_limits_applies_torque_beyond_the_mjcf_range():
    # PD at d_scale 0 commands about 91 N m on joint 2 early on (measured, see the report).
    settings = resolve(overrides={"controller": "pd", "duration": 0.5, "d_scale": 0.0, "torque_limit": LIMIT})
    a = Experiment(settings).simulate().arrays()
    np.testing.assert_array_equal(a["tau"], np.clip(a["tau_cmd"], -np.array(LIMIT), LIMIT))
    assert np.abs(a["tau"][:, 1]).max() > 50.0  # beyond the MJCF's 50 N m
    assert np.abs(a["tau_cmd"][:, 1]).max() > np.abs(a["tau"][:, 1]).max()  # and still saturated at 90
