"""tune's rounds (issue 24): each trial runs as soon as it is asked and is told as soon as it
and those before it are back, yet the study is the one of asking a whole round, running it,
then telling it in trial order: replayed here on Optuna alone with the tune's own results."""

from __future__ import annotations

import csv

import optuna

from puma_contact.grid.tune import TuneOptions, run_tune
from puma_contact.settings import resolve, search_space


def test_the_trials_are_those_of_whole_rounds_asked_then_told_in_order(tmp_path):
    base = resolve(overrides={"controller": "pd", "duration": 0.5})
    space = tuple(search_space(base, {}))
    # TPE samples its first 10 trials at random, whatever was told: the trials after them
    # depend on the order of asks and tells. The last round holds one trial.
    jobs, trials = 2, 13
    run_tune(TuneOptions(base, space, trials=trials, seed=3, jobs=jobs, record="none"), tmp_path, report=lambda _: None)
    with (tmp_path / "trials.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == trials

    free = [g for g in space if not g.fixed]
    distributions = {g.key: optuna.distributions.FloatDistribution(g.low, g.high, log=True) for g in free}
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="minimize", sampler=optuna.samplers.TPESampler(seed=3))
    for start in range(0, trials, jobs):
        asked = [study.ask(distributions) for _ in range(min(jobs, trials - start))]
        for trial, row in zip(asked, rows[start:], strict=False):
            assert {k: repr(v) for k, v in trial.params.items()} == {g.key: row[f"{g.key}_factor"] for g in free}
            if row["status"] == "completed":
                study.tell(trial, float(row["objective"]))
            else:
                study.tell(trial, state=optuna.trial.TrialState.FAIL)
