"""Defaults pinned to the spec, and the validation bounds from a list kept here.

The values below are copied from /work/shared/design/EXPERIMENT.md (sections 1, 3, 7, 8 and 9)
and the paper's Table 1 (shared/paper/arhfpc.md), never read from the code under test, so a
changed default or a removed bound fails here.
"""

from __future__ import annotations

import pytest

from puma_contact.settings import SettingsError, flatten, resolve

# EXPERIMENT.md section 9 and issue 11: force metrics after the first 2 s, settling to +-1 N,
# held for 1 s. contact_grace (1 s) is the project's choice, documented in defaults.toml.
METRICS = {
    "metrics.transient": 2.0,
    "metrics.settle_band": 1.0,
    "metrics.settle_hold": 1.0,
    "metrics.contact_grace": 1.0,
}

# Section 3: friction (2), the scales, the paper's phases; (66) amplitude 1.5.
DISTURBANCES = {
    "friction.phi1": 0.2,
    "friction.gamma1": 1.0,
    "friction.phi2": 0.5,
    "friction.gamma2": 0.5,
    "friction.phi3": 0.5,
    "friction.gamma3": 0.5,
    "d_scale": 1.0,
    "tau_d_scale": 1.0,
    "tau_d_amplitude": 1.5,
    "disturbance_seed": 0,
}

# Table 1 (and section 7's reading of it), the saturation limits (9), the task's force and the wall.
TABLE_1 = {
    "arhfpc.k0": [2.0, 2.0, 2.0],
    "arhfpc.k1": [300.0, 300.0, 200.0],
    "arhfpc.k2": [300.0, 300.0, 200.0],
    "arhfpc.observer_gain": [1.0, 1.0, 1.0],
    "arhfpc.t0": 0.01,
    "arhfpc.ka": [1.0, 1.0, 1.0],
    "arhfpc.rbf_nodes": 60,
    "arhfpc.rbf_width": 3.0,
    "arhfpc.adaptation_gain": 300.0,
    "arhfpc.leakage": 0.02,
    "k_e_nominal": 100.0,
    "arhfpc.kp0": 10.0,
    "arhfpc.ki0": 5.0,
    "arhfpc.omega": 0.01,
    "pd.kp": 200.0,
    "pd.kd": 150.0,
    "smc.ks1": [10.0, 10.0, 10.0],
    "smc.ks2": [15.0, 15.0, 15.0],
    "backstepping.kb1": [50.0, 50.0, 50.0],
    "backstepping.kb2": [45.0, 45.0, 45.0],
    "force_pi.kp0": 10.0,
    "force_pi.ki0": 5.0,
    "torque_limit": [50.0, 50.0, 30.0],
    "lambda_d": 20.0,
    "wall.k_e": 100.0,
    "wall.x_e": 1.0,
    "control_period": 0.001,
    "dt": 0.001,
    "duration": 30.0,
}

# Section 8: what each scenario changes.
SCENARIOS = {
    1: {"tau_d_amplitude": 1.5, "uncertainty.dM": 0.0, "uncertainty.dC": 0.0, "uncertainty.dG": 0.0},
    2: {"tau_d_amplitude": 5.0, "uncertainty.dM": 0.0, "uncertainty.dC": 0.0, "uncertainty.dG": 0.0},
    3: {"tau_d_amplitude": 1.5, "uncertainty.dM": 0.4, "uncertainty.dC": 0.5, "uncertainty.dG": 0.2},
}

# Validation bounds, as this test expects them.
MUST_BE_POSITIVE = (
    "duration",
    "dt",
    "control_period",
    "torque_limit",
    "k_e_nominal",
    "wall.k_e",
    "pd.kp",
    "pd.kd",
    "recording.block_ticks",
    "metrics.settle_band",
    "arhfpc.k1",
    "arhfpc.k2",
    "arhfpc.t0",
    "arhfpc.observer_gain",
    "arhfpc.rbf_nodes",
    "arhfpc.rbf_width",
    "arhfpc.fuzzy_error_scale",
    "arhfpc.fuzzy_rate_scale",
    "arhfpc.omega",
    "smc.ks1",
    "smc.ks2",
    "backstepping.kb1",
    "backstepping.kb2",
)
MUST_BE_NON_NEGATIVE = (
    "d_scale",
    "tau_d_scale",
    "tau_d_amplitude",
    "disturbance_seed",
    "lambda_d",
    "wall.friction",
    "wall.damping_ratio",
    "friction.phi1",
    "friction.gamma1",
    "friction.phi2",
    "friction.gamma2",
    "friction.phi3",
    "friction.gamma3",
    "force_pi.kp0",
    "force_pi.ki0",
    "metrics.transient",
    "metrics.settle_hold",
    "metrics.contact_grace",
    "faults.joint_limit_margin",
    "faults.plate_stop_margin",
    "faults.max_contact_loss",
    "arhfpc.k0",
    "arhfpc.ka",
    "arhfpc.adaptation_gain",
    "arhfpc.leakage",
    "arhfpc.kp0",
    "arhfpc.ki0",
    "arhfpc.dkp_step",
    "arhfpc.dki_step",
)
# Other rules: (override, words the one-line error must contain).
OTHER_RULES = (
    ({"dt": 0.002}, "dt"),
    ({"dt": 1e-7}, "dt"),
    ({"dt": 0.0003}, "divide"),
    ({"control_period": 2.0, "dt": 0.001}, "control_period"),
    ({"recording.view_rate": 59.0}, "recording.view_rate"),
    ({"recording.view_rate": 1001.0}, "recording.view_rate"),
    ({"duration": 0.0005}, "duration"),
    ({"arhfpc.rbf_range": [2.0, 2.0]}, "arhfpc.rbf_range"),
    ({"arhfpc.observer": "kalman"}, "arhfpc.observer"),
    ({"controller": "lqr"}, "controller"),
    ({"scenario": 4}, "scenario"),
    ({"task": "circle"}, "task"),
    ({"hybrid": "both"}, "hybrid"),
    ({"wall.k_e": float("inf")}, "finite"),
    ({"wall.x_e": float("nan")}, "finite"),
)


def _with_first(value, x):
    """The value with its (first) number replaced by x."""
    return [x] + list(value[1:]) if isinstance(value, list) else type(value)(x)


@pytest.mark.parametrize("table", [METRICS, DISTURBANCES, TABLE_1], ids=["metrics", "disturbances", "table1"])
def test_defaults_are_the_spec(table):
    flat = flatten(resolve())
    assert {k: flat[k] for k in table} == table


@pytest.mark.parametrize("scenario", [1, 2, 3])
def test_scenarios_are_the_spec(scenario):
    flat = flatten(resolve(scenario))
    assert {k: flat[k] for k in SCENARIOS[scenario]} == SCENARIOS[scenario]
    assert flat["d_scale"] == 1.0 and flat["friction.phi1"] == 0.2  # every scenario has (65) and (2)


@pytest.mark.parametrize("key", MUST_BE_POSITIVE)
def test_zero_is_rejected_where_a_value_must_be_positive(key):
    bad = _with_first(flatten(resolve())[key], 0)
    with pytest.raises(SettingsError, match=r"must be > 0") as info:
        resolve(overrides={key: bad})
    assert key in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("key", MUST_BE_NON_NEGATIVE)
def test_negative_is_rejected_and_zero_accepted_where_a_value_must_be_non_negative(key):
    default = flatten(resolve())[key]
    with pytest.raises(SettingsError, match=r"must be >= 0") as info:
        resolve(overrides={key: _with_first(default, -1)})
    assert key in str(info.value) and "\n" not in str(info.value)
    assert flatten(resolve(overrides={key: _with_first(default, 0)}))[key] == _with_first(default, 0)


@pytest.mark.parametrize(("override", "words"), OTHER_RULES, ids=[str(o) for o, _ in OTHER_RULES])
def test_other_rules(override, words):
    with pytest.raises(SettingsError, match=words) as info:
        resolve(overrides=override)
    assert "\n" not in str(info.value)
