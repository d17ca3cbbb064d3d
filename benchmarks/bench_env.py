"""Benchmark of puma_contact.experiment.env: control ticks per wall second of `ContactEnv.step`, against
the compiled loop of `run` in the same process.

Variants, interleaved (A B C A B C ...) over --rounds rounds so that load from other
processes hits them alike, each over --ticks ticks of the same settings (ARHFPC, scenario 1):

  compiled run     Experiment(settings).simulate(keep_rows=False), simulate() timed
  env, controller  ContactEnv(controller="arhfpc"): step(None) per tick, the steps timed
  env, torque      ContactEnv(): step(tau) per tick with a fixed torque, the steps timed

It prints ticks/s per variant (median, min, max over rounds) and each env variant's
slowdown against the compiled run of the same round (median, min, max).

    python benchmarks/bench_env.py              # 2000 ticks, 5 rounds
    python benchmarks/bench_env.py --ticks 500 --rounds 3
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

import numpy as np

from puma_contact.experiment.env import ContactEnv
from puma_contact.experiment.loop import Experiment
from puma_contact.settings import resolve


def compiled(ticks: int) -> float:
    exp = Experiment(resolve(overrides={"duration": ticks * 0.001}))
    begin = time.perf_counter()
    exp.simulate(keep_rows=False)
    return time.perf_counter() - begin


def stepped(ticks: int, controller: str | None, action: np.ndarray | None) -> float:
    env = ContactEnv(controller=controller, duration=ticks * 0.001)
    env.reset()
    begin = time.perf_counter()
    for _ in range(ticks):
        env.step(action)
    return time.perf_counter() - begin


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    variants: dict[str, Callable[[int], float]] = {
        "compiled run": compiled,
        "env, controller": lambda n: stepped(n, "arhfpc", None),
        "env, torque": lambda n: stepped(n, None, np.array([0.0, -20.0, 5.0])),
    }
    for run in variants.values():  # warm-up: imports, numba's cache
        run(50)
    times: dict[str, list[float]] = {name: [] for name in variants}
    load = os.getloadavg()[0]
    for _ in range(args.rounds):
        for name, run in variants.items():
            times[name].append(run(args.ticks))
    print(f"{args.ticks} ticks x {args.rounds} rounds; load average {load:.1f} before, {os.getloadavg()[0]:.1f} after")
    print(f"{'variant':16s} {'ticks/s median':>15s} {'min':>9s} {'max':>9s}   slowdown vs compiled (min-max)")
    for name, wall in times.items():
        rates = [args.ticks / w for w in wall]
        ratios = [w / c for w, c in zip(wall, times["compiled run"], strict=True)]
        slowdown = (
            "" if name == "compiled run" else f"{statistics.median(ratios):.0f}x ({min(ratios):.0f}-{max(ratios):.0f})"
        )
        print(f"{name:16s} {statistics.median(rates):15.0f} {min(rates):9.0f} {max(rates):9.0f}   {slowdown}")


if __name__ == "__main__":
    main()
