"""Defaults pinned to the spec, and the validation bounds from a list kept here.

The values below are copied from /work/shared/design/EXPERIMENT.md (sections 1, 3, 7, 8 and 9)
and the paper's Table 1 (shared/paper/arhfpc.md), never read from the code under test, so a
changed default or a removed bound fails here.
"""

from __future__ import annotations

import shutil

import pytest

from puma_contact.robot.resources import experiments_dir
from puma_contact.settings import SettingsError, _matches, flatten, merge, parse_override, resolve, unflatten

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


# Values at the edges of the rules, which must be accepted.
ACCEPTED = (
    {"dt": 1e-6},
    {"dt": 0.001},
    {"recording.view_rate": 60.0},
    {"recording.view_rate": 1000.0},
    {"duration": 0.001},
    {"arhfpc.rbf_range": [1.0, 1.0001]},
)


@pytest.mark.parametrize("override", ACCEPTED, ids=[str(o) for o in ACCEPTED])
def test_values_at_the_edges_are_accepted(override):
    flat = flatten(resolve(overrides=override))
    assert {k: flat[k] for k in override} == override


# Whole one-line messages, written out here.
MESSAGES = (
    ({"scenario": 4}, "setting scenario=4: allowed values are 1, 2, 3"),
    ({"controller": "lqr"}, "setting controller='lqr': allowed values are arhfpc, pd, smc, backstepping"),
    ({"duration": True}, "setting duration=True: expected a number"),
    ({"arhfpc.rbf_nodes": 1.5}, "setting arhfpc.rbf_nodes=1.5: expected an integer"),
    ({"arhfpc.observer": 1}, "setting arhfpc.observer=1: expected a string"),
    ({"torque_limit": [True, 50.0, 30.0]}, "setting torque_limit=[True, 50.0, 30.0]: expected a list of 3 numbers"),
    ({"duration": 10**400}, "setting duration=100000000000...: too large for a number"),
    ({"torque_limit": [10**400, 1, 1]}, "setting torque_limit=100000000000...: too large for a number"),
    ({"wall.k_e": float("inf")}, "setting wall.k_e=inf: must be finite"),
    ({"pd.kp": 0.0}, "setting pd.kp=0.0: must be > 0"),
    ({"d_scale": -1.0}, "setting d_scale=-1.0: must be >= 0"),
    ({"arhfpc.rbf_range": [2.0, 1.0]}, "setting arhfpc.rbf_range=[2.0, 1.0]: needs low < high"),
    ({"arhfpc.observer": "kalman"}, "setting arhfpc.observer='kalman': allowed values are mdo, standard"),
    ({"dt": 0.002}, "setting dt=0.002: the physics step must be between 1e-06 and 0.001 s"),
    ({"dt": 0.0003}, "setting dt=0.0003: must divide control_period=0.001 into whole steps"),
    ({"recording.view_rate": 30.0}, "setting recording.view_rate=30.0: allowed 60 to 1000 Hz"),
    ({"duration": 0.0005}, "setting duration=0.0005: must be >= control_period"),
    ({"preset": "nope"}, "setting preset='nope': allowed values are contact, paper"),
    ({"wall.ke": 1.0}, "unknown setting 'wall.ke' (did you mean wall.k_e?)"),
    ({"zzzzzz": 1.0}, "unknown setting 'zzzzzz'"),
)


@pytest.mark.parametrize(("override", "message"), MESSAGES, ids=[m for _, m in MESSAGES])
def test_error_messages(override, message):
    with pytest.raises(SettingsError) as info:
        resolve(overrides=override)
    assert str(info.value) == message


def test_a_dotted_override_changes_the_nested_value_and_not_the_base():
    base = resolve()
    again = merge(base, {"wall.k_e": 250}, flatten(base))
    assert again["wall"]["k_e"] == 250.0 and "wall.k_e" not in again
    assert base["wall"]["k_e"] == 100.0  # merge copies
    assert resolve(overrides={"wall.k_e": 250})["wall"]["k_e"] == 250.0


def test_parse_override():
    assert parse_override("wall.k_e=200") == ("wall.k_e", 200)
    assert parse_override(" controller = pd ") == ("controller", "pd")
    assert parse_override("torque_limit=[1, 2, 3]") == ("torque_limit", [1, 2, 3])
    with pytest.raises(SettingsError, match=r"^--set 'k_e': expected key=value$"):
        parse_override("k_e")


def test_a_table_pattern_covers_only_its_own_table():
    assert _matches("smc.ks1", ("smc.*",)) and _matches("d_scale", ("d_scale",))
    assert not _matches("smcx", ("smc.*",)) and not _matches("scenario", ("smc.*",))
    assert not _matches("d_scale_x", ("d_scale",))


def test_a_preset_in_another_folder_is_found_and_must_set_every_key(tmp_path):
    folder = tmp_path / "experiments"
    shutil.copytree(experiments_dir(), folder)
    paper = (folder / "presets" / "paper.toml").read_text()
    (folder / "presets" / "mine.toml").write_text(paper.replace("omega = 0.01", "omega = 0.02"))
    assert resolve(folder=folder, overrides={"preset": "mine"})["arhfpc"]["omega"] == 0.02
    (folder / "presets" / "short.toml").write_text(
        "\n".join(line for line in paper.splitlines() if not line.startswith(("k0 ", "ka ")))
    )
    with pytest.raises(SettingsError) as info:
        resolve(folder=folder, overrides={"preset": "short"})
    assert str(info.value) == "preset 'short' does not set arhfpc.k0, arhfpc.ka"


def test_a_value_must_have_its_defaults_type():
    # Through merge with a schema of our own: a boolean, and a default of a type settings never uses.
    with pytest.raises(SettingsError, match=r"^setting flag=1: expected a boolean$"):
        merge({"flag": True}, {"flag": 1}, {"flag": True})
    with pytest.raises(SettingsError, match=r"^setting pair=1: expected tuple$"):
        merge({"pair": (1, 2)}, {"pair": 1}, {"pair": (1, 2)})
    assert merge({"flag": True}, {"flag": False}, {"flag": True}) == {"flag": False}


def test_unflatten_inverts_flatten():
    settings = resolve(3)
    assert unflatten(flatten(settings)) == settings
    assert unflatten({"a.b.c": 1, "a.d": 2, "e": 3}) == {"a": {"b": {"c": 1}, "d": 2}, "e": 3}
