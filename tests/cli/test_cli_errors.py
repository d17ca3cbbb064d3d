"""Reliability: settings validation, runtime faults, interrupts, outputs, determinism, smoke.

The command line runs for real in subprocesses (real MuJoCo, real MCAP files, real
signals); the recordings are read back with readback.read_recording. The settings are also
checked in-process: a TOML route through a broken copy of experiments/, and property tests
(hypothesis) of resolve() and parse_override().

Tests named after a bug once found in src keep it fixed.
"""

from __future__ import annotations

import csv
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import cli
from hypothesis import HealthCheck, given
from hypothesis import settings as hsettings
from hypothesis import strategies as st

from puma_contact.experiment.runner import run_recorded
from puma_contact.grid.backends import write_atomic
from puma_contact.recording.readback import read_recording
from puma_contact.robot.resources import experiments_dir
from puma_contact.settings import (
    CHOICES,
    MAX_DT,
    NON_NEGATIVE,
    POSITIVE,
    SettingsError,
    flatten,
    parse_override,
    resolve,
)

try:
    import psutil
except ImportError:  # pragma: no cover - psutil is optional; /proc is the fallback
    psutil = None

EXIT_USAGE, EXIT_FAULT = 2, 3
T_FAULT = re.compile(r"at t=(\d+\.\d{3}) s")


def start_cli(*args: str, cwd: Path) -> subprocess.Popen:
    """A CLI process in its own session: a signal sent to it reaches it alone, not pytest."""
    return subprocess.Popen(
        [sys.executable, "-m", "puma_contact", *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def one_error_line(proc: subprocess.CompletedProcess) -> str:
    """The single stderr line of a rejected command (and no traceback); progress lines
    (off a terminal, every 10 %) are not errors."""
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = [line for line in proc.stderr.strip().splitlines() if not line.startswith("progress: ")]
    assert len(lines) == 1, proc.stderr
    return lines[0]


def each(jobs: dict[str, Any], fn) -> dict[str, Any]:
    """fn(value) for every job, one after the other (the command line runs in this process)."""
    return {key: fn(value) for key, value in jobs.items()}


def wait_for(predicate, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


# =========================================================================== 1. bad settings (CLI)

# (id, extra CLI args, text the one stderr line must contain: the setting and its value)
BAD_SETTINGS = [
    ("unknown-key", ["--set", "wall.ke=1"], ["'wall.ke'", "did you mean wall.k_e?"]),
    ("unknown-top-key", ["--set", "lamda_d=5"], ["'lamda_d'", "did you mean lambda_d?"]),
    ("unknown-table", ["--set", "wall=3"], ["'wall'"]),
    ("string-for-number", ["--set", "wall.k_e=abc"], ["wall.k_e='abc'", "expected a number"]),
    ("quoted-string-for-number", ["--set", "duration='30'"], ["duration='30'", "expected a number"]),
    ("list-too-short", ["--set", "torque_limit=[50,50]"], ["torque_limit=[50, 50]", "list of 3"]),
    ("list-with-string", ["--set", "torque_limit=[50,'a',30]"], ["torque_limit=[50, 'a', 30]"]),
    ("scalar-for-list", ["--set", "torque_limit=50"], ["torque_limit=50", "list of 3"]),
    ("bool-for-float", ["--set", "lambda_d=true"], ["lambda_d=True", "expected a number"]),
    ("float-for-int", ["--set", "recording.block_ticks=1.5"], ["recording.block_ticks=1.5", "integer"]),
    ("number-for-string", ["--set", "task=3"], ["task=3", "expected a string"]),
    ("negative-duration", ["--duration", "-1"], ["duration=-1.0", "> 0"]),
    ("duration-below-period", ["--set", "duration=0.0005"], ["duration=0.0005", "control_period"]),
    ("dt-too-big", ["--dt", "0.002"], ["dt=0.002", "0.001"]),
    ("dt-not-dividing", ["--dt", "0.0003"], ["dt=0.0003", "control_period=0.001"]),
    ("negative-d_scale", ["--set", "d_scale=-0.5"], ["d_scale=-0.5", ">= 0"]),
    ("zero-torque-limit", ["--set", "torque_limit=[50,0,30]"], ["torque_limit=[50.0, 0.0, 30.0]", "> 0"]),
    ("negative-torque-limit", ["--set", "torque_limit=[50,50,-30]"], ["torque_limit=[50.0, 50.0, -30.0]"]),
    ("zero-k1", ["--set", "arhfpc.k1=[300,0,200]"], ["arhfpc.k1=[300.0, 0.0, 200.0]", "> 0"]),
    ("negative-k1", ["--set", "arhfpc.k1=[-1,300,200]"], ["arhfpc.k1=[-1.0, 300.0, 200.0]", "> 0"]),
    ("zero-wall-k_e", ["--set", "wall.k_e=0"], ["wall.k_e=0.0", "> 0"]),
    ("negative-wall-k_e", ["--set", "wall.k_e=-100"], ["wall.k_e=-100.0", "> 0"]),
    ("nan", ["--set", "lambda_d=nan"], ["lambda_d=nan", "finite"]),
    ("inf", ["--set", "wall.k_e=inf"], ["wall.k_e=inf", "finite"]),
    ("negative-fault-limit", ["--set", "faults.max_contact_loss=-1"], ["faults.max_contact_loss=-1.0", ">= 0"]),
    ("view-rate", ["--set", "recording.view_rate=30"], ["recording.view_rate=30.0"]),
    ("rbf-range", ["--set", "arhfpc.rbf_range=[2,-2]"], ["arhfpc.rbf_range=[2.0, -2.0]", "low < high"]),
    # Unreachable plate: the task finds it; the line names wall.x_e and the height (x_e + lambda_d / k_e).
    ("unreachable-x_e", ["--set", "wall.x_e=3"], ["wall.x_e", "z=3.2000"]),
    ("unknown-scenario", ["--scenario", "7"], ["scenario=7", "1, 2, 3"]),
    ("text-scenario", ["--scenario", "abc"], ["scenario='abc'"]),
    ("unknown-controller", ["--controller", "foo"], ["controller='foo'", "arhfpc, pd, smc, backstepping"]),
    ("unknown-task", ["--task", "foo"], ["task='foo'", "plate_sweep, paper_joint"]),
    ("unknown-hybrid", ["--hybrid", "foo"], ["hybrid='foo'", "projected, literal"]),
    ("unknown-preset", ["--set", "preset=foo"], ["preset='foo'", "contact, paper"]),
    ("unknown-observer", ["--set", "arhfpc.observer=foo"], ["arhfpc.observer='foo'", "mdo, standard"]),
    ("set-without-value", ["--set", "novalue"], ["--set 'novalue'", "key=value"]),
    ("set-without-key", ["--set", "=3"], ["--set '=3'", "key=value"]),
]

HUGE_INT = "1" + "0" * 400  # a valid TOML integer that no float can hold

BAD_SETTINGS_BUGS = [
    pytest.param(
        "huge-integer",
        ["--set", f"lambda_d={HUGE_INT}"],
        ["lambda_d="],
        id="huge-integer",
    ),
    pytest.param(
        "subnormal-dt",
        ["--dt", "5e-324"],
        ["dt=5e-324"],
        id="subnormal-dt",
    ),
    pytest.param(
        "float-scenario",
        ["--scenario", "1.0"],
        ["setting scenario=1.0"],
        id="float-scenario",
    ),
]


def _bad_run(case: tuple[str, list[str], Path]) -> subprocess.CompletedProcess:
    _, args, folder = case
    folder.mkdir(parents=True)
    base = ["run", "--controller", "pd", "--set", "duration=0.1"]
    return cli(*base, *args, "--out", str(folder / "out" / "x.mcap"), cwd=folder)


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory):
    """Every bad-setting command, run at once; each in its own empty folder."""
    root = tmp_path_factory.mktemp("bad")
    cases = [(c[0], c[1]) for c in BAD_SETTINGS] + [(p.values[0], p.values[1]) for p in BAD_SETTINGS_BUGS]
    jobs = {name: (name, args, root / name) for name, args in cases}
    return {name: (proc, root / name) for name, proc in zip(jobs, each(jobs, _bad_run).values(), strict=False)}


def _check_rejected(bad_runs, name: str, needles: list[str]) -> None:
    proc, folder = bad_runs[name]
    line = one_error_line(proc)
    assert proc.returncode == EXIT_USAGE, (proc.returncode, proc.stdout, proc.stderr)
    assert line.startswith("puma-contact: error: "), line
    for needle in needles:
        assert needle in line, f"{needle!r} not in {line!r}"
    assert proc.stdout == ""
    assert list(folder.rglob("*.mcap")) == []


@pytest.mark.parametrize("name, args, needles", BAD_SETTINGS, ids=[c[0] for c in BAD_SETTINGS])
def test_bad_setting_exits_2_with_one_line_and_no_recording(bad_runs, name, args, needles):
    _check_rejected(bad_runs, name, needles)


@pytest.mark.parametrize("name, args, needles", BAD_SETTINGS_BUGS)
def test_bad_setting_bugs(bad_runs, name, args, needles):
    _check_rejected(bad_runs, name, needles)


# --------------------------------------------------------------------------- the TOML route


@pytest.fixture
def experiments_copy(tmp_path) -> Path:
    folder = tmp_path / "experiments"
    shutil.copytree(experiments_dir(), folder)
    return folder


def _append(path: Path, text: str) -> None:
    path.write_text(path.read_text() + "\n" + text + "\n")


def _replace(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, (path, old)
    path.write_text(text.replace(old, new, 1))


# (id, how to break the copy, resolve() keyword arguments, texts the one-line message contains)
BAD_TOML = [
    (
        "defaults-syntax",
        lambda f: _append(f / "defaults.toml", "duration = = 3"),
        {},
        ["defaults.toml", "not valid TOML"],
    ),
    (
        "defaults-unclosed-table",
        lambda f: _append(f / "defaults.toml", "[wall"),
        {},
        ["defaults.toml", "not valid TOML"],
    ),
    (
        "defaults-dt",
        lambda f: _replace(f / "defaults.toml", "dt = 0.001 ", "dt = 0.0003"),
        {},
        ["dt=0.0003", "control_period"],
    ),
    (
        "scenario-syntax",
        lambda f: _append(f / "scenario1.toml", "tau_d_amplitude 1.5"),
        {},
        ["scenario1.toml", "not valid TOML"],
    ),
    (
        "scenario-wrong-type",
        lambda f: _replace(f / "scenario1.toml", "tau_d_amplitude = 1.5", 'tau_d_amplitude = "big"'),
        {},
        ["tau_d_amplitude='big'", "expected a number"],
    ),
    (
        "scenario-bool",
        lambda f: _replace(f / "scenario2.toml", "tau_d_amplitude = 5.0", "tau_d_amplitude = true"),
        {"scenario": 2},
        ["tau_d_amplitude=True"],
    ),
    (
        "scenario-unknown-key",
        lambda f: _replace(f / "scenario1.toml", "tau_d_amplitude = 1.5", "tau_d_amplitud = 1.5"),
        {},
        ["'tau_d_amplitud'", "did you mean tau_d_amplitude?"],
    ),
    (
        "scenario-list-length",
        lambda f: _append(f / "scenario1.toml", "torque_limit = [1.0, 2.0]"),
        {},
        ["torque_limit=[1.0, 2.0]", "list of 3"],
    ),
    (
        "scenario-negative",
        lambda f: _append(f / "scenario3.toml", "[friction]\nphi1 = -0.2"),
        {"scenario": 3},
        ["friction.phi1=-0.2", ">= 0"],
    ),
    (
        "scenario-missing",
        lambda f: (f / "scenario2.toml").unlink(),
        {"scenario": 2},
        ["scenario2.toml", "does not exist"],
    ),
    (
        "preset-missing-key",
        lambda f: _replace(f / "presets" / "contact.toml", "k1 = [50.0, 50.0, 50.0]", ""),
        {"overrides": {"preset": "contact"}},
        ["preset 'contact'", "arhfpc.k1"],
    ),
    (
        "preset-syntax",
        lambda f: _append(f / "presets" / "paper.toml", "k1 = [300.0, "),
        {},
        ["paper.toml", "not valid TOML"],
    ),
    (
        "preset-bad-observer",
        lambda f: _replace(f / "presets" / "paper.toml", 'observer = "mdo"', 'observer = "kalman"'),
        {},
        ["arhfpc.observer='kalman'"],
    ),
]


@pytest.mark.parametrize("name, breaks, kwargs, needles", BAD_TOML, ids=[c[0] for c in BAD_TOML])
def test_bad_toml_gives_one_line_settings_error(experiments_copy, name, breaks, kwargs, needles):
    assert resolve(folder=experiments_copy)["scenario"] == 1  # the intact copy resolves
    breaks(experiments_copy)
    with pytest.raises(SettingsError) as info:
        resolve(folder=experiments_copy, **kwargs)
    message = str(info.value)
    assert "\n" not in message, message
    for needle in needles:
        assert needle in message, f"{needle!r} not in {message!r}"
    # The package's own files are untouched.
    assert resolve()["tau_d_amplitude"] == 1.5


# =========================================================================== 2. property tests

SCHEMA = flatten(resolve())
KNOWN = sorted(SCHEMA)


def _matches(key: str, patterns: tuple[str, ...]) -> bool:
    return any(key == p or (p.endswith(".*") and key.startswith(p[:-1])) for p in patterns)


FLOATS = st.floats(allow_nan=True, allow_infinity=True)
NUMBERS = st.one_of(
    FLOATS,
    st.integers(),
    st.integers(-10, 10),
    st.sampled_from([0.0, -0.0, 1e-4, 3e-4, 5e-4, 1e-3, 2e-3, 0.5, 1.0, 3.0, 1e308, 5e-324]),
)
CHOICE_VALUES = [v for values in CHOICES.values() for v in values] + ["paper", "contact"]
SCALARS = st.one_of(NUMBERS, st.booleans(), st.text(max_size=8), st.sampled_from(CHOICE_VALUES))
VALUES = st.one_of(
    SCALARS,
    st.lists(st.one_of(NUMBERS, st.booleans()), max_size=4),
    st.lists(SCALARS, max_size=3),
    st.dictionaries(st.text(max_size=3), NUMBERS, max_size=2),
)
UNKNOWN_KEYS = st.one_of(
    st.text(max_size=12),
    st.sampled_from(KNOWN).map(lambda k: k + "x"),
    st.sampled_from(KNOWN).map(lambda k: k.replace(".", "_").replace("_", "", 1)),
    st.sampled_from(KNOWN).map(lambda k: k.split(".")[0] + ".nosuch"),
)


def _near_default(key: str) -> st.SearchStrategy:
    """A value of the right type near the default: most such overrides resolve."""
    default = SCHEMA[key]
    if isinstance(default, bool):
        return st.booleans()
    if isinstance(default, float):
        return st.sampled_from([0.5, 1.0, 2.0, -1.0, 0.0]).map(lambda f: default * f)
    if isinstance(default, int):
        return st.sampled_from([default, default + 1, max(default - 1, 0), -default])
    if isinstance(default, list):
        return st.sampled_from([0.5, 1.0, 2.0, -1.0]).map(lambda f: [v * f for v in default])
    if key in CHOICES or key == "preset":
        return st.sampled_from(CHOICE_VALUES)
    return st.just(default)


PAIRS = st.one_of(
    st.tuples(st.sampled_from(KNOWN), VALUES),
    st.tuples(UNKNOWN_KEYS, VALUES),
    st.sampled_from(KNOWN).flatmap(lambda k: st.tuples(st.just(k), _near_default(k))),
    st.sampled_from(KNOWN).flatmap(lambda k: st.tuples(st.just(k), _near_default(k))),
)
OVERRIDES = st.lists(PAIRS, max_size=5).map(dict)


def _check_resolved(settings: dict[str, Any], overrides: dict[str, Any]) -> None:
    flat = flatten(settings)
    assert set(flat) == set(SCHEMA)
    for key, value in flat.items():
        default = SCHEMA[key]
        assert type(value) is type(default), (key, value)
        if isinstance(value, list):
            assert len(value) == len(default) and all(type(v) is float for v in value), (key, value)
        if isinstance(value, (int, float, list)) and not isinstance(value, bool):
            items = value if isinstance(value, list) else [value]
            assert all(math.isfinite(v) for v in items), (key, value)
            if _matches(key, POSITIVE):
                assert all(v > 0 for v in items), (key, value)
            if _matches(key, NON_NEGATIVE):
                assert all(v >= 0 for v in items), (key, value)
    for key, allowed in CHOICES.items():
        assert flat[key] in allowed
    assert flat["dt"] <= MAX_DT
    for key, value in overrides.items():
        assert flat[key] == value, (key, value)  # every override was applied (coerced)


def test_resolve_raises_settings_error_or_returns_valid_settings():
    outcomes = {"resolved": 0, "rejected": 0}

    # 100 examples: with the sign checks of settings.py removed, 10 of 10 seeds found it (5 of 10
    # at 25, 8 of 10 at 50). The narrower bugs of commit 86651e5 (an unguarded overflow, look-alike
    # choices) it found at no count up to 200: the explicit tests below keep those.
    @hsettings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(OVERRIDES)
    def prop(overrides):
        try:
            settings = resolve(overrides=overrides)
        except SettingsError as exc:
            assert "\n" not in str(exc) and str(exc), repr(exc)
            outcomes["rejected"] += 1
        else:
            _check_resolved(settings, overrides)
            outcomes["resolved"] += 1

    prop()
    # The strategy reaches both sides.
    assert outcomes["resolved"] > 0 and outcomes["rejected"] > 0, outcomes


@hsettings(max_examples=200, deadline=None)
@given(
    st.one_of(
        st.text(),
        st.tuples(st.sampled_from(KNOWN), st.text(max_size=12)).map(lambda kv: f"{kv[0]}={kv[1]}"),
        st.tuples(st.text(max_size=6), st.sampled_from(["=", " = ", "=="]), st.text(max_size=8)).map("".join),
    )
)
def test_parse_override_returns_a_pair_or_raises_settings_error(text):
    try:
        key, value = parse_override(text)
    except SettingsError as exc:
        assert "\n" not in str(exc)
        name, sep, _ = text.partition("=")
        assert not sep or not name.strip()
    else:
        name, sep, _ = text.partition("=")
        assert sep and key == name.strip() and key
        assert value is not None


@pytest.mark.parametrize(
    "overrides",
    [
        {"lambda_d": 10**400},
        {"torque_limit": [10**400, 1, 1]},
        {"recording.block_ticks": 10**400},
        {"dt": 5e-324},
        {"dt": 1e-10, "control_period": 1e308},
    ],
    ids=["float-setting", "list-setting", "int-setting", "subnormal-dt", "huge-period"],
)
def test_overflowing_values_are_settings_errors(overrides):
    with pytest.raises(SettingsError):
        resolve(overrides=overrides)


def test_scenario_true_is_named_as_a_bad_setting():
    with pytest.raises(SettingsError, match=r"setting scenario=True"):
        resolve(overrides={"scenario": True})


# =========================================================================== 3. runtime faults

# (id, CLI args, what the reason says)
FAULTS = {
    "non-finite": (
        ["--controller", "pd", "--set", "pd.kp=1e308", "--set", "pd.kd=1e308", "--duration", "0.5"],
        r"^non-finite state or torque at t=",
    ),
    # A soft plate (20 N would need 2 m of travel) and no slip: the force loop pushes it to its stop.
    "wall-stop": (
        ["--controller", "smc", "--set", "wall.k_e=10", "--set", "d_scale=0", "--duration", "2"],
        r"^the probe pushed the wall's plate 0.495 m in, to the end of its 0.5 m travel \(a hard stop, "
        r"no longer a spring\) at t=",
    ),
    "contact-loss": (
        ["--controller", "pd", "--set", "faults.max_contact_loss=0.05", "--duration", "2"],
        r"^contact lost for more than 0.05 s at t=",
    ),
    "joint-limit": (
        ["--controller", "pd", "--set", "faults.joint_limit_margin=0.01", "--duration", "1.5"],
        r"^joint \d is 0\.0\d\d rad beyond its range at t=",
    ),
    # Torque limits beyond mjMAXVAL (1e10) let a huge command through: MuJoCo flags bad ctrl.
    "mujoco-warning": (
        ["--controller", "pd", "--set", "torque_limit=[1e11,1e11,1e11]", "--set", "pd.kp=1e13", "--duration", "0.5"],
        r"^MuJoCo warning: bad ctrl at t=",
    ),
}


@pytest.fixture(scope="module")
def fault_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("faults")

    def one(name):
        folder = root / name
        folder.mkdir()
        return cli("run", *FAULTS[name][0], "--out", "f.mcap", cwd=folder), folder / "f.mcap"

    return each({name: name for name in FAULTS}, one)


@pytest.mark.parametrize("name", list(FAULTS))
def test_runtime_fault_ends_the_run_cleanly(fault_runs, name):
    proc, path = fault_runs[name]
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == EXIT_FAULT, (proc.stdout, proc.stderr)
    status_line = next(line for line in proc.stdout.splitlines() if line.startswith("status: "))
    reason = re.fullmatch(r"status: fault \((.*)\)", status_line).group(1)
    assert re.search(FAULTS[name][1], reason), reason
    t_fault = float(T_FAULT.search(reason).group(1))
    assert "recording: f.mcap (partial)" in proc.stdout
    rec = read_recording(path)
    assert rec.complete
    assert rec.status["status"] == "fault" and rec.status["reason"] == reason
    # The recording ends at the fault: every tick before it, none after.
    assert rec.status["ticks"] == len(rec.rows) > 0
    assert abs(rec.status["sim_time"] - t_fault) <= 1e-3 + 1e-9
    t = rec.arrays()["t"]
    assert t[-1] < t_fault + 1e-9
    assert np.isfinite(rec.rows).all()


def test_compare_records_a_faulting_cell_and_finishes_the_others(tmp_path):
    # At d_scale 0.5 backstepping loses contact from the end of the grace time on; pd holds it for 1.5 s.
    proc = cli(
        "compare",
        "--no-figures",
        "--duration",
        "1.5",
        "--set",
        "d_scale=0.5",
        "--set",
        "faults.max_contact_loss=0.05",
        "--controllers",
        "pd,backstepping",
        "--scenarios",
        "1",
        "--jobs",
        "2",
        "--out",
        "grid",
        cwd=tmp_path,
    )
    assert "Traceback" not in proc.stderr, proc.stderr
    # A fault is a result: the grid exits 0 and counts it on stderr (issue 14, finding 3).
    assert proc.returncode == 0, (proc.stdout, proc.stderr)
    assert "1 of 2 runs ended in a fault" in proc.stderr
    grid = tmp_path / "grid"
    with (grid / "table.csv").open() as f:
        rows = {r["controller"]: r for r in csv.DictReader(f)}
    assert rows["pd"]["status"] == "completed" and rows["pd"]["reason"] == ""
    assert rows["backstepping"]["status"] == "fault"
    assert re.fullmatch(r"contact lost for more than 0.05 s at t=1\.\d{3} s", rows["backstepping"]["reason"])
    assert f"fault: {rows['backstepping']['reason']}" in (grid / "table.md").read_text()
    for controller, status in (("pd", "completed"), ("backstepping", "fault")):
        rec = read_recording(grid / f"s1_{controller}.mcap")
        assert rec.complete and rec.status["status"] == status
    assert rec.status["reason"] == rows["backstepping"]["reason"]
    assert len(read_recording(grid / "s1_pd.mcap").rows) == 1500


def test_a_fault_at_the_first_tick_gives_a_readable_recording(tmp_path):
    # Regression: at commit 7e99697 readback.py:83 raised "ValueError: cannot reshape array of size 0"
    # for a recording with zero ticks.
    # A plate stop margin as large as the plate's travel: the fault fires at t = 0.
    s = resolve(overrides={"controller": "pd", "duration": 0.2, "faults.plate_stop_margin": 0.5})
    result = run_recorded(s, tmp_path / "z.mcap")
    assert result.status == "fault" and result.ticks == 0
    rec = read_recording(tmp_path / "z.mcap")
    assert rec.complete and rec.status["status"] == "fault" and len(rec.rows) == 0


def test_compare_with_a_cell_that_faults_at_the_first_tick(tmp_path):
    # Regression: the figures (compare.py:126) read every recording, and a zero-tick one crashed
    # readback (traceback, exit 1) at commit 7e99697.
    proc = cli(
        "compare",
        "--duration",
        "0.1",
        "--set",
        "faults.plate_stop_margin=0.5",
        "--controllers",
        "pd",
        "--scenarios",
        "1",
        "--jobs",
        "1",
        "--out",
        "grid",
        cwd=tmp_path,
    )
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == 0, (proc.stdout, proc.stderr)  # a fault is a result (issue 14)
    with (tmp_path / "grid" / "table.csv").open() as f:
        (row,) = list(csv.DictReader(f))
    assert (
        row["status"] == "fault"
        and row["reason"].startswith("the probe pushed the wall's plate 0 m in")  # travel 0.5 m - margin 0.5 m
        and "at t=0" in row["reason"]
    )


def test_grid_with_an_unreachable_cell_starts_no_run(tmp_path):
    proc = cli(
        "sweep",
        "--param",
        "wall.x_e",
        "--values",
        "1.0,3",
        "--controllers",
        "pd",
        "--duration",
        "0.2",
        "--jobs",
        "1",
        "--out",
        "grid",
        cwd=tmp_path,
    )
    assert proc.returncode == EXIT_USAGE
    assert "wall.x_e" in one_error_line(proc)
    assert list(tmp_path.rglob("*.mcap")) == []


# =========================================================================== 4. interrupts


def _wait_until_recording(path: Path, timeout: float = 60.0) -> None:
    """Until at least one block of ticks is readable on disk."""
    # The header, metadata and attachments take about 30 kB, a block of 1000 ticks a chunk of
    # about 0.5 MB written at once.
    wait_for(lambda: path.exists() and path.stat().st_size > 100_000, timeout, f"{path} to hold a block of ticks")


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_signal_stops_a_run_with_a_complete_recording(tmp_path, sig, code):
    path = tmp_path / "long.mcap"
    proc = start_cli(
        "run", "--controller", "pd", "--set", "d_scale=0", "--duration", "600", "--out", "long.mcap", cwd=tmp_path
    )
    try:
        _wait_until_recording(path)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert "Traceback" not in err, err
    assert proc.returncode == code, (out, err)
    assert "recording: long.mcap (partial)" in out
    name = signal.Signals(sig).name
    assert re.search(rf"status: interrupted \({name} at t=\d+\.\d{{3}} s\)", out), out
    rec = read_recording(path)
    assert rec.complete
    assert rec.status["status"] == "interrupted"
    assert re.fullmatch(rf"{name} at t=\d+\.\d{{3}} s", rec.status["reason"])
    assert rec.status["ticks"] == len(rec.rows) >= 1000  # at least the block seen on disk
    assert len(rec.rows) < 600_000


def _processes_naming(text: str) -> list[int]:
    """Pids (other than this one) whose command line contains text, and that are not zombies."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if text in cmdline and state != "Z":
            pids.append(int(entry.name))
    return pids


@pytest.fixture(scope="module")
def interrupted_compare(tmp_path_factory):
    """`compare --duration 600 --jobs 2` on 2 x 2 cells, SIGTERM once both first runs are
    recording (long, steady runs at d_scale 0, so that the signal comes first)."""
    cwd = tmp_path_factory.mktemp("cmp_int")
    out = cwd / "grid"
    proc = start_cli(
        "compare",
        "--set",
        "d_scale=0",
        "--duration",
        "600",
        "--jobs",
        "2",
        "--controllers",
        "pd,smc",
        "--scenarios",
        "1,2",
        "--out",
        str(out),
        cwd=cwd,
    )
    try:
        for name in ("s1_pd.mcap", "s1_smc.mcap"):
            _wait_until_recording(out / name)
        workers = []
        if psutil is not None:
            workers = psutil.Process(proc.pid).children(recursive=True)
            assert len(workers) >= 2
        before = set(p.name for p in out.glob("*.mcap"))
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return {"proc": proc, "stdout": stdout, "stderr": stderr, "out": out, "workers": workers, "before": before}


def test_sigterm_stops_a_compare_without_tables_or_workers(interrupted_compare):
    r = interrupted_compare
    proc, out = r["proc"], r["out"]
    assert proc.returncode == 143, (r["stdout"], r["stderr"])
    line = one_error_line(subprocess.CompletedProcess([], proc.returncode, r["stdout"], r["stderr"]))
    assert "stopped by SIGTERM" in line and "no table written" in line
    assert not (out / "table.md").exists() and not (out / "table.csv").exists()
    assert [p.name for p in out.iterdir() if p.name.endswith(".tmp")] == []
    # The runs that were going keep complete recordings, closed as interrupted by the signal.
    for name in ("s1_pd.mcap", "s1_smc.mcap"):
        rec = read_recording(out / name)
        assert rec.complete and rec.status["status"] == "interrupted", name
        assert rec.status["reason"].startswith("SIGTERM at t="), rec.status
        assert 1000 <= len(rec.rows) < 600_000
    # No worker outlives the command.
    for worker in r["workers"]:
        gone = not psutil.pid_exists(worker.pid)
        if not gone:
            try:
                gone = worker.status() == psutil.STATUS_ZOMBIE or not worker.is_running()
            except psutil.NoSuchProcess:
                gone = True
        assert gone, worker
    assert _processes_naming(str(out)) == []


def test_sigterm_starts_no_new_run(interrupted_compare):
    out = interrupted_compare["out"]
    assert interrupted_compare["proc"].returncode == 143
    assert sorted(p.name for p in out.glob("*.mcap")) == sorted(interrupted_compare["before"])


# =========================================================================== 5. outputs


def test_existing_output_without_force_is_untouched(tmp_path):
    first = cli("run", "--controller", "pd", "--duration", "0.1", "--out", "x.mcap", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    path = tmp_path / "x.mcap"
    os.utime(path, ns=(1_000_000_000, 1_000_000_000))  # an old mtime: any write would change it
    before = path.read_bytes()
    again = cli("run", "--controller", "pd", "--duration", "0.2", "--out", "x.mcap", cwd=tmp_path)
    assert again.returncode == EXIT_USAGE
    line = one_error_line(again)
    assert "x.mcap" in line and "--force" in line
    assert path.read_bytes() == before
    assert path.stat().st_mtime_ns == 1_000_000_000


def test_output_under_a_regular_file_exits_2(tmp_path):
    blocker = tmp_path / "somefile"
    blocker.write_text("not a folder\n")
    proc = cli("run", "--controller", "pd", "--duration", "0.1", "--out", "somefile/x.mcap", cwd=tmp_path)
    assert proc.returncode == EXIT_USAGE
    line = one_error_line(proc)
    assert "somefile/x.mcap" in line and "cannot create the folder" in line
    assert blocker.read_text() == "not a folder\n"
    assert list(tmp_path.rglob("*.mcap")) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a 0o500 folder (see the regular-file test)")
def test_unwritable_output_folder_exits_2(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        proc = cli("run", "--controller", "pd", "--duration", "0.1", "--out", "ro/x.mcap", cwd=tmp_path)
    finally:
        folder.chmod(0o700)
    assert proc.returncode == EXIT_USAGE
    assert "not writable" in one_error_line(proc)
    assert not (folder / "x.mcap").exists()


def test_output_must_be_mcap_and_fit_on_the_disk(tmp_path):
    procs = each(
        {
            "suffix": ["--duration", "0.1", "--out", "x.txt"],
            "disk": ["--duration", "1e9", "--out", "x.mcap"],  # needs about 800 TB
        },
        lambda args: cli("run", "--controller", "pd", *args, cwd=tmp_path),
    )
    assert procs["suffix"].returncode == EXIT_USAGE and ".mcap" in one_error_line(procs["suffix"])
    assert procs["disk"].returncode == EXIT_USAGE and "disk space" in one_error_line(procs["disk"])
    assert list(tmp_path.iterdir()) == []


def test_write_atomic_replaces_by_rename_and_leaves_no_temp_file(tmp_path):
    path = tmp_path / "table.csv"
    write_atomic(path, "old\n")
    with path.open() as old:  # a reader holding the old file keeps seeing all of it
        inode = path.stat().st_ino
        write_atomic(path, "new\n" * 1000)
        assert old.read() == "old\n"
    assert path.read_text() == "new\n" * 1000
    assert path.stat().st_ino != inode  # a new file renamed over the old one, not rewritten in place
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.csv"]


def test_write_atomic_failure_keeps_the_old_file_and_no_temp_file(tmp_path):
    path = tmp_path / "table.md"
    write_atomic(path, "old\n")
    with pytest.raises(UnicodeEncodeError):
        write_atomic(path, "half a table\n" * 1000 + "\udcff")
    assert path.read_text() == "old\n"  # holds: the target is never half written
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.md"]


# =========================================================================== 6. determinism


def test_same_settings_give_bit_identical_recordings(tmp_path):
    s = resolve(overrides={"controller": "arhfpc", "scenario": 2, "duration": 0.3})
    a = run_recorded(s, tmp_path / "a.mcap", keep_rows=True)
    b = run_recorded(s, tmp_path / "b.mcap", keep_rows=True)
    assert a.status == b.status == "completed"
    ra, rb = read_recording(tmp_path / "a.mcap"), read_recording(tmp_path / "b.mcap")
    assert ra.rows.shape == (300, ra.layout.width)
    assert np.array_equal(ra.rows, rb.rows)
    assert np.array_equal(a.rows, b.rows)
    assert np.array_equal(ra.rows, a.rows)  # the recording holds exactly the computed rows


def test_compare_jobs_1_and_2_give_the_same_table(tmp_path):
    args = ["compare", "--no-figures", "--duration", "0.3", "--controllers", "pd,smc", "--scenarios", "1,2"]
    procs = each(
        {jobs: jobs for jobs in ("1", "2")}, lambda jobs: cli(*args, "--jobs", jobs, "--out", f"j{jobs}", cwd=tmp_path)
    )
    tables = {}
    for jobs, proc in procs.items():
        assert proc.returncode == 0, proc.stderr
        folder = tmp_path / f"j{jobs}"
        with (folder / "table.csv").open() as f:
            tables[jobs] = [{k: v for k, v in row.items() if k != "wall_time"} for row in csv.DictReader(f)]
        assert [p.name for p in folder.iterdir() if p.name.endswith(".tmp")] == []
    assert len(tables["1"]) == 4
    assert [(r["controller"], r["scenario"]) for r in tables["1"]] == [
        ("pd", "1"),
        ("smc", "1"),
        ("pd", "2"),
        ("smc", "2"),
    ]
    assert tables["1"] == tables["2"]
    assert np.array_equal(
        read_recording(tmp_path / "j1" / "s2_smc.mcap").rows, read_recording(tmp_path / "j2" / "s2_smc.mcap").rows
    )


# =========================================================================== 7. smoke


def test_smoke_command_passes_with_a_junit_report(tmp_path):
    script = Path(sys.executable).with_name("puma-contact")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "puma_contact"]
    proc = subprocess.run(
        [*command, "smoke", "--duration", "0.2", "--junit", "r.xml"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, (proc.stdout, proc.stderr)
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 25, proc.stdout
    runs, summary = lines[:-1], lines[-1]
    assert summary == "smoke: 24 passed, 0 failed"
    assert all(line.startswith("ok ") for line in runs), proc.stdout
    seen = {tuple(line.split()[1:5]) for line in runs}  # task, "scenario", N, controller
    assert seen == {
        (task, "scenario", str(s), c)
        for task in CHOICES["task"]
        for s in CHOICES["scenario"]
        for c in CHOICES["controller"]
    }
    suite = ET.parse(tmp_path / "r.xml").getroot()
    assert suite.tag == "testsuite"
    assert suite.get("tests") == "24" and suite.get("failures") == "0"
    cases = suite.findall("testcase")
    assert len(cases) == 24
    assert len({(c.get("classname"), c.get("name")) for c in cases}) == 24
    assert suite.findall(".//failure") == []
    assert [p.name for p in tmp_path.iterdir()] == ["r.xml"]  # recordings went to a temporary folder
