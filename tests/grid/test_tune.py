"""`puma-contact tune` (issue 29): the search space from experiments/search_space.toml, a
seeded study that repeats itself on the local pool and on Dask, best.toml that reproduces
the best trial, faults as failed trials, --resume after SIGINT, and bad input."""

from __future__ import annotations

import csv
import signal
from pathlib import Path

import numpy as np
import pytest
from conftest import cli
from processes import finish, rejected, start, wait_for

import puma_contact
from puma_contact.control.kinds import KINDS
from puma_contact.grid.backends import METRIC_KEYS
from puma_contact.grid.tune import TuneOptions, run_tune
from puma_contact.recording.readback import read_recording
from puma_contact.settings import flatten, resolve, search_space

VOLATILE = {"wall_time"}
# A PD tune where large kp throws joint 3 past its stop: some trials fault, some complete.
FAULTING = {"duration": 0.5, "torque_limit": [1e11, 1e11, 1e11]}
FAULTING_SET = ("--set", "torque_limit=[1e11,1e11,1e11]", "--set", "tune.pd.kp=[1, 1e11]")


def _trials(folder: Path, drop: set[str] = VOLATILE) -> list[dict[str, str]]:
    with (folder / "trials.csv").open() as f:
        return [{k: v for k, v in row.items() if k not in drop} for row in csv.DictReader(f)]


@pytest.mark.parametrize("row", KINDS, ids=lambda row: row.name)
def test_every_kind_has_a_search_space_of_positive_gains_two_decades_wide(row):
    """Each gain of the kind's table is a setting whose paper value is > 0 (log-uniform needs
    it), and its default range is 0.1x to 10x of that value."""
    s = resolve(overrides={"controller": row.name, "preset": "paper"})
    space = search_space(s, {})
    assert space
    flat = flatten(s)
    for gain in space:
        assert np.all(np.asarray(flat[gain.key], dtype=float) > 0), gain.key
        assert (gain.low, gain.high) == (0.1, 10.0)
        assert np.log10(gain.high / gain.low) == 2.0


def test_set_narrows_and_fixes_a_gain():
    s = resolve(overrides={"controller": "pd"})
    space = {g.key: g for g in search_space(s, {"tune.pd.kp": [0.5, 2], "tune.pd.force_pi.ki0": [1, 1]})}
    assert (space["pd.kp"].low, space["pd.kp"].high) == (0.5, 2.0)
    assert space["force_pi.ki0"].fixed and not space["pd.kp"].fixed


def _options(**kwargs) -> TuneOptions:
    base = resolve(overrides=dict(FAULTING, controller="pd"))
    space = tuple(search_space(base, {"tune.pd.kp": [1, 1e11]}))
    return TuneOptions(base, space, trials=4, seed=3, jobs=2, record="none", **kwargs)


def test_a_seeded_tune_repeats_itself_on_the_local_pool_and_on_dask(tmp_path):
    pytest.importorskip("distributed")
    for name in ("local1", "local2", "dask"):
        (tmp_path / name).mkdir()
    run_tune(_options(), tmp_path / "local1", report=lambda _: None)
    run_tune(_options(), tmp_path / "local2", report=lambda _: None)
    run_tune(_options(backend="dask", scheduler="local:1"), tmp_path / "dask", report=lambda _: None)
    first = _trials(tmp_path / "local1")
    assert len(first) == 4
    assert {r["status"] for r in first} == {"fault", "completed"}  # both kinds of trial are compared
    assert len({r["pd.kp"] for r in first}) == 4
    assert _trials(tmp_path / "local2") == first
    assert _trials(tmp_path / "dask") == first


@pytest.fixture(scope="module")
def faulting_tune(tmp_path_factory):
    cwd = tmp_path_factory.mktemp("tune")
    proc = cli(
        "tune", "--controller", "pd", "--trials", "4", "--duration", "0.5", "--jobs", "2", "--seed", "3",
        *FAULTING_SET, "--out", "t", cwd=cwd,
    )  # fmt: skip
    return proc, cwd / "t"


def test_a_fault_is_a_failed_trial_with_its_reason_and_partial_metrics(faulting_tune):
    proc, folder = faulting_tune
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == 0, (proc.stdout, proc.stderr)
    rows = _trials(folder)
    faults = [r for r in rows if r["status"] == "fault"]
    assert faults and len(rows) == 4  # the faults count against the budget of 4
    for r in faults:
        assert "beyond its range at t=" in r["reason"]
        assert r["objective"] == "nan"  # not a result for the sampler
        assert np.isfinite(float(r["max_tau1"]))  # the part the run ran is measured
        assert f"trial {r['trial']}: fault ({r['reason']})" in proc.stdout
    assert sum(line.startswith("trial ") for line in proc.stdout.splitlines()) == 4
    for name in ("best.toml", "best.mcap", "history.png", "gains.png", "study.db"):
        assert (folder / name).is_file(), name


def test_best_toml_reproduces_the_best_trial_exactly(faulting_tune):
    proc, folder = faulting_tune
    rows = [r for r in _trials(folder) if r["status"] == "completed"]
    best = min(rows, key=lambda r: float(r["objective"]))
    assert f"best: trial {best['trial']}," in proc.stdout
    assert "its metrics are the trial's" in proc.stdout  # best.mcap: the trial run again
    result = puma_contact.run(config=str(folder / "best.toml"), keep_rows=False)
    assert result.status == "completed"
    for key in METRIC_KEYS:  # the CSV holds repr() of each float: equal text is the same number
        assert str(result.metrics[key]) == best[key], key
    # A compare of another scenario with --config best.toml gets that scenario's disturbance.
    # Regression: a full dump of the settings pinned scenario 1's tau_d_amplitude (1.5) in all three.
    other = resolve(overrides={"scenario": 2, "config": str(folder / "best.toml")})
    assert other["tau_d_amplitude"] == resolve(scenario=2)["tau_d_amplitude"] == 5.0
    assert other["pd"]["kp"] == float(best["pd.kp"])


def _tune_args(folder: Path, record: str, *extra: str) -> list[str]:
    return [
        "tune", "--controller", "pd", "--trials", "6", "--config", "paper_sim", "--duration", "4", "--jobs", "1",
        "--seed", "5", "--record", record, "--out", str(folder), *extra,
    ]  # fmt: skip


def test_resume_after_sigint_continues_the_study_without_repeating_a_trial(tmp_path):
    folder = tmp_path / "stopped"
    proc = start(*_tune_args(folder, "full"), cwd=tmp_path)  # a process of its own: it gets the signal
    # With --record full a trial's recording appears when it starts: stop the third one.
    wait_for(lambda: (folder / "trials" / "trial_0002.mcap").exists() or proc.poll() is not None, 120, "trial 2")
    proc.send_signal(signal.SIGINT)
    stopped = finish(proc)
    assert stopped.returncode == 130, (stopped.stdout, stopped.stderr)
    assert "tune stopped by SIGINT; the study is kept" in stopped.stderr
    rows = _trials(folder)
    assert [r["status"] for r in rows] == ["completed", "completed", "interrupted"]
    rec = read_recording(folder / "trials" / "trial_0002.mcap")
    assert rec.complete and rec.status["status"] == "interrupted"
    resumed = cli(*_tune_args(folder, "full", "--resume"), cwd=tmp_path)
    assert resumed.returncode == 0, (resumed.stdout, resumed.stderr)
    assert "trial 0:" not in resumed.stdout and "trial 3:" in resumed.stdout
    after = [r for r in _trials(folder) if r["status"] != "interrupted"]
    assert len(after) == 6
    assert after[:2] == rows[:2]  # the trials done before the stop are kept, not run again
    assert len({r["pd.kp"] for r in after}) == 6
    # The stopped round is asked again: the study is the one that never stopped.
    whole = cli(*_tune_args(tmp_path / "whole", "none"), cwd=tmp_path)
    assert whole.returncode == 0, whole.stderr
    drop = VOLATILE | {"trial"}
    assert [{k: v for k, v in r.items() if k not in drop} for r in after] == _trials(tmp_path / "whole", drop)


BAD = {
    "unknown-gain": (["--set", "tune.pd.kq=[1, 2]"], ["unknown setting 'tune.pd.kq'", "tune.pd.kp"]),
    "low-above-high": (["--set", "tune.pd.kp=[2, 1]"], ["tune.pd.kp=[2.0, 1.0]", "low <= high"]),
    "non-positive": (["--set", "tune.pd.kd=[0, 1]"], ["tune.pd.kd=[0.0, 1.0]", "> 0"]),
    "objective": (["--objective", "speed"], ["--objective speed", "i_rse"]),
    "overflow": (["--set", "tune.pd.kp=[1, 1e307]"], ["high ends", "pd.kp=inf"]),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_input_is_one_line_and_exit_2(tmp_path, name):
    args, needles = BAD[name]
    proc = cli("tune", "--controller", "pd", "--trials", "2", *args, "--out", "t", cwd=tmp_path)
    rejected(proc, *needles)
    assert not (tmp_path / "t").exists()


def test_an_unknown_controller_is_one_line_and_exit_2(tmp_path):
    rejected(cli("tune", "--controller", "pdq", "--trials", "2", cwd=tmp_path), "controller='pdq'", "arhfpc")


def test_resume_needs_a_study_and_a_study_needs_resume(tmp_path):
    (tmp_path / "t").mkdir()
    rejected(cli("tune", "--controller", "pd", "--trials", "2", "--resume", "--out", "t", cwd=tmp_path), "no tune")
    (tmp_path / "t" / "study.db").write_bytes(b"")
    rejected(cli("tune", "--controller", "pd", "--trials", "2", "--out", "t", cwd=tmp_path), "--resume")
