"""Benchmark of `tune`: trials per minute, against the bare loop's cost of one trial.

Runs outside the test suite, in one process. Each round first times the baseline, one
trial's run in this process (`Experiment(settings)` and `simulate(keep_rows=False)`, the
setup and the loop timed apart), then a whole tune (`grid.tune.run_tune`) of --trials trials
at --jobs, in a fresh folder, through the same code as `puma-contact tune`. Statistics are
over the rounds (median, min-max); the ratio is per round (paired), then summarised.

Where a trial's time goes: `worker` is the trial's wall time in its worker (setup and
loop, trials.csv's wall_time); `first round` is the round that starts the worker processes
(imports, the compiled loop's cache); the rest of the wall time per trial is the client's
(the sampler, the SQLite study, the pool's hand-over, rounds waiting for their slowest trial).

    python benchmarks/bench_tune.py                       # 10 s ARHFPC trials in paper_sim, jobs 2
    python benchmarks/bench_tune.py --trials 40 --rounds 3 --json benchmarks/results/bench_tune.json
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

from puma_contact.experiment.loop import Experiment
from puma_contact.grid.tune import TuneOptions, run_tune
from puma_contact.settings import parse_override, resolve, search_space


def _baseline(settings: dict) -> tuple[float, float]:
    """(setup, loop) seconds of one trial's run in this process."""
    t0 = time.perf_counter()
    experiment = Experiment(settings)
    t1 = time.perf_counter()
    experiment.simulate(keep_rows=False)
    return t1 - t0, time.perf_counter() - t1


def _tune(options: TuneOptions) -> dict[str, float]:
    stamps: list[float] = []
    with tempfile.TemporaryDirectory(prefix="bench-tune-") as tmp:
        start = time.perf_counter()
        run_tune(options, Path(tmp), report=lambda _line: stamps.append(time.perf_counter()))
        wall = time.perf_counter() - start
        with (Path(tmp) / "trials.csv").open() as f:
            rows = list(csv.DictReader(f))
    worker = [float(r["wall_time"]) for r in rows[options.jobs :]]  # after the first round
    sim = [float(r["sim_time"]) for r in rows]
    return {
        "wall": wall,
        "trials_per_min": 60.0 * len(rows) / wall,
        "first_round": stamps[options.jobs - 1] - start,
        "worker_mean": statistics.fmean(worker),
        "client_per_trial": (wall - (stamps[options.jobs - 1] - start)) / (len(rows) - options.jobs)
        - statistics.fmean(worker) / options.jobs,
        "completed": sum(r["status"] == "completed" for r in rows),
        "sim_share": sum(sim) / (len(rows) * options.base["duration"]),
    }


def _summary(values: list[float]) -> dict[str, float]:
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="arhfpc")
    ap.add_argument("--config", default="paper_sim")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--record", default="none", help="none | metrics (adds the best trial's recorded run)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    overrides = dict(parse_override(text) for text in args.set)
    overrides.update(controller=args.controller, config=args.config, duration=args.duration)
    base = resolve(overrides=overrides)
    options = TuneOptions(base, tuple(search_space(base, {})), args.trials, jobs=args.jobs, record=args.record)
    _baseline(base)  # warm-up: the compiled loop's cache, MuJoCo
    rounds = []
    for i in range(args.rounds):
        setup, loop = _baseline(base)
        tune = _tune(options)
        # The ratio: wall per trial per job over the bare loop's run (1 = no overhead at all).
        ratio = tune["wall"] * args.jobs / args.trials / (setup + loop)
        rounds.append({"baseline_setup": setup, "baseline_loop": loop, **tune, "ratio": ratio})
        print(f"round {i + 1}: " + ", ".join(f"{k} {v:.4g}" for k, v in rounds[-1].items()), flush=True)
    keys = list(rounds[0])
    result = {
        "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "python": platform.python_version()},
        "load_average": os.getloadavg(),
        "settings": {**vars(args), "json": str(args.json)},
        "summary": {k: _summary([r[k] for r in rounds]) for k in keys},
        "rounds": rounds,
    }
    print(f"\n{args.trials} trials of {args.duration:g} s ({args.controller}, {args.config}), jobs {args.jobs}:")
    print("| measure | median | min | max |\n|---|---|---|---|")
    for k in keys:
        s = result["summary"][k]
        print(f"| {k} | {s['median']:.4g} | {s['min']:.4g} | {s['max']:.4g} |")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
