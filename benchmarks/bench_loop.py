"""Benchmark of the closed loop: simulated seconds per wall second, against MuJoCo's floor.

Runs outside the test suite, in one process. The variants are interleaved (A B C ... A B C
...) over several rounds so that load from other processes hits all of them alike; every
statistic is over the rounds (median, min, max), and every ratio is taken per round between
variants of the same round (paired), then summarised.

Variants, each over the same simulated duration (--duration, default 5 s; 1 ms steps):

  floor                      mujoco.mj_step(m, d, nstep=N) in one call, zero control
  python loop                for-loop of mujoco.mj_step(m, d), do-nothing control callback
  <controller> no recording  Experiment(settings).simulate(keep_rows=False), only simulate() timed
  arhfpc no rec (incl setup) Experiment(settings) + simulate(), timed together
  arhfpc MCAP                runner.run_recorded(settings, x.mcap), the whole call timed
  arhfpc MCAP + rrd          run_recorded(..., rerun=RerunTargets(save=x.rrd)), whole call timed
  ..., nominal closed_form   ARHFPC unrecorded and with MCAP again, with `nominal = "closed_form"`
  gravity_pd compiled plugin examples/my_compiled_controller.py, as "<controller> no recording";
                             also against "pd no recording", the built-in of the same work

Then (--grid, default on) the compare grid (4 controllers x 3 scenarios, --grid-duration)
at jobs 1 and 2, and optionally (--full-compare) `puma-contact compare --duration 30 --jobs 2`
as a subprocess. --profile CONTROLLER runs cProfile on one closed-loop simulate() instead.

    python -m pip install ".[test]"                  # once, in any environment
    python benchmarks/bench_loop.py                    # defaults: 5 s, 5 rounds, grid on
    python benchmarks/bench_loop.py --profile arhfpc   # cProfile, top 25 by tottime
    python benchmarks/bench_loop.py --table benchmarks/results/bench_loop.json benchmarks/results/bench_loop_30s.json
"""

from __future__ import annotations

import argparse
import cProfile
import datetime as _dt
import gc
import io
import json
import os
import platform
import pstats
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import mujoco

from puma_contact.control.base import HybridController
from puma_contact.control.pd import pd_law
from puma_contact.experiment.loop import Experiment
from puma_contact.experiment.runner import run_recorded
from puma_contact.grid.compare import GridOptions, run_compare
from puma_contact.plugins import register_controller
from puma_contact.recording import recorder as recording
from puma_contact.recording.targets import RerunTargets
from puma_contact.robot.model import load_scene_model
from puma_contact.settings import CHOICES, parse_override, resolve

CONTROLLERS = tuple(CHOICES["controller"])  # arhfpc, pd, smc, backstepping
SCENARIOS = tuple(CHOICES["scenario"])
DEFAULT_JSON = Path(__file__).resolve().parent / "results" / "bench_loop.json"
FLOOR = "floor (mj_step nstep=N)"
PYLOOP = "python loop + noop callback"
NOREC_SETUP = "arhfpc no recording (incl. setup)"
MCAP = "arhfpc MCAP"
MCAP_RRD = "arhfpc MCAP + rrd"
PYTHON_PD = "pd, Python callback path"
COMPILED_PLUGIN = "gravity_pd compiled plugin"  # examples/my_compiled_controller.py
PLUGIN_TARGET = 1.10  # issue 23: the compiled plugin's wall time within 10 % of the built-in pd's
CLOSED_FORM = {"nominal": "closed_form"}  # robot/closed_form.py instead of MuJoCo's passes
NOREC_CF = "arhfpc no recording, nominal closed_form"
MCAP_CF = "arhfpc MCAP, nominal closed_form"
BUDGETS = {MCAP: 1.3, MCAP_RRD: 1.6}  # the budgets, wall time against no recording
# Targets of the compiled loop (issue 12), wall time per simulated second over the floor's.
TARGETS = {**{f"{c} no recording": 2.5 for c in CONTROLLERS}, MCAP: 3.0, MCAP_RRD: 4.0}
# Issue 24's targets, the same measure.
TARGETS_24 = {"arhfpc no recording": 1.5, NOREC_CF: 1.5, MCAP: 1.8, MCAP_CF: 1.8, MCAP_RRD: 2.5}


def norec(controller: str) -> str:
    return f"{controller} no recording"


@dataclass
class Sample:
    """One timed call: wall seconds of the timed region, plus optional named parts."""

    wall: float
    sim: float  # simulated seconds the call covered (less than --duration if the run faulted)
    parts: dict[str, float] = field(default_factory=dict)
    extra: dict[str, float] = field(default_factory=dict)
    note: str = ""


@dataclass
class Variant:
    name: str
    run: Callable[[int], Sample]  # round index -> sample
    samples: list[Sample] = field(default_factory=list)


# ---------------------------------------------------------------- variants


def make_variants(duration: float, tmp: Path, overrides: dict | None = None) -> list[Variant]:
    overrides = dict(overrides or {}, duration=duration)
    base = resolve(overrides=overrides)
    dt = base["dt"]
    n_steps = round(duration / dt)

    model = load_scene_model()
    model.opt.timestep = dt
    data = mujoco.MjData(model)

    def floor(_: int) -> Sample:
        mujoco.mj_resetData(model, data)
        data.ctrl[:] = 0.0
        gc.collect()
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, nstep=n_steps)
        wall = time.perf_counter() - t0
        assert abs(data.time - n_steps * dt) < 1e-6 * duration + 1e-9, data.time
        return Sample(wall, n_steps * dt)

    def noop(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        pass

    def python_loop(_: int) -> Sample:
        mujoco.mj_resetData(model, data)
        data.ctrl[:] = 0.0
        step = mujoco.mj_step
        gc.collect()
        mujoco.set_mjcb_control(noop)
        try:
            t0 = time.perf_counter()
            for _k in range(n_steps):
                step(model, data)
            wall = time.perf_counter() - t0
        finally:
            mujoco.set_mjcb_control(None)
        return Sample(wall, n_steps * dt)

    def closed_loop(controller: str, extra: dict | None = None) -> Callable[[int], Sample]:
        settings = resolve(overrides=dict(overrides, controller=controller, **(extra or {})))

        def run(_: int) -> Sample:
            experiment = Experiment(settings)  # outside the timed region
            gc.collect()
            t0 = time.perf_counter()
            result = experiment.simulate(keep_rows=False)
            wall = time.perf_counter() - t0
            return Sample(wall, result.sim_time, extra={"inner_wall": result.wall_time}, note=note(result))

        return run

    def python_path(_: int) -> Sample:
        """The PD law as a Python controller (a user's own): the callback path of the loop."""
        experiment = Experiment(resolve(overrides=dict(overrides, controller="pd")))
        experiment.controller = PythonPD(experiment.settings)
        gc.collect()
        t0 = time.perf_counter()
        result = experiment.simulate(keep_rows=False)
        wall = time.perf_counter() - t0
        return Sample(wall, result.sim_time, note=note(result))

    arhfpc = resolve(overrides=dict(overrides, controller="arhfpc"))
    arhfpc_cf = resolve(overrides=dict(overrides, controller="arhfpc", **CLOSED_FORM))

    def norec_with_setup(_: int) -> Sample:
        gc.collect()
        t0 = time.perf_counter()
        experiment = Experiment(arhfpc)
        t1 = time.perf_counter()
        result = experiment.simulate(keep_rows=False)
        wall = time.perf_counter() - t0
        return Sample(wall, result.sim_time, parts={"setup": t1 - t0, "simulate": wall - (t1 - t0)}, note=note(result))

    def recorded(rrd: bool, settings: dict = arhfpc) -> Callable[[int], Sample]:
        def run(i: int) -> Sample:
            path = tmp / f"x_{i}_{'rrd' if rrd else 'mcap'}.mcap"
            rrd_path = tmp / f"x_{i}.rrd"
            rerun = RerunTargets(save=str(rrd_path)) if rrd else None
            gc.collect()
            t0 = time.perf_counter()
            result = run_recorded(settings, path, keep_rows=False, rerun=rerun)
            wall = time.perf_counter() - t0
            # result.wall_time is simulate()'s own clock (the loop and the sinks' writes);
            # the rest of the call is construction of the experiment, recorder and Rerun
            # sink, plus closing them (summary, index, status).
            extra = {"mcap_bytes": path.stat().st_size}
            if rrd:
                extra["rrd_bytes"] = rrd_path.stat().st_size
            path.unlink(missing_ok=True)
            rrd_path.unlink(missing_ok=True)
            return Sample(
                wall,
                result.sim_time,
                parts={"simulate (inner clock)": result.wall_time, "setup + close": wall - result.wall_time},
                extra=extra,
                note=note(result),
            )

        return run

    variants = [Variant(FLOOR, floor), Variant(PYLOOP, python_loop)]
    variants += [Variant(norec(c), closed_loop(c)) for c in CONTROLLERS]
    variants += [Variant(PYTHON_PD, python_path)]
    variants += [Variant(COMPILED_PLUGIN, closed_loop(register_controller(compiled_plugin())))]
    variants += [
        Variant(NOREC_SETUP, norec_with_setup),
        Variant(MCAP, recorded(False)),
        Variant(MCAP_RRD, recorded(True)),
        Variant(NOREC_CF, closed_loop("arhfpc", CLOSED_FORM)),
        Variant(MCAP_CF, recorded(False, arhfpc_cf)),
    ]
    return variants


def compiled_plugin() -> type:
    """The example's compiled gravity PD (examples/ is not a package)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
    from my_compiled_controller import GravityPDCompiled

    return GravityPDCompiled


class PythonPD(HybridController):
    """PD (61) written in Python, as a user's controller would be."""

    name = "pd"

    def position_law(self, meas, ref):  # type: ignore[no-untyped-def]
        return pd_law(self.x1_err, self.x1_err_rate, 200.0, 150.0)


def note(result) -> str:
    """'' for a completed run, else how it ended (the rates then cover the simulated time it reached)."""
    return "" if result.status == "completed" else f"{result.status}: {result.reason}"


# ---------------------------------------------------------------- statistics


def summary(values: list[float]) -> dict[str, float]:
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def analyse(variants: list[Variant], dt: float) -> dict:
    """Every rate is per simulated second the call covered, so a run that faulted early still
    gives its true speed (flagged in `note`); ratios are paired per round."""
    by_name = {v.name: v for v in variants}

    def per_sim(v: Variant) -> list[float]:  # wall seconds per simulated second
        return [s.wall / s.sim for s in v.samples]

    floor = per_sim(by_name[FLOOR])
    norec_setup = [s.wall for s in by_name[NOREC_SETUP].samples]
    out = {}
    for v in variants:
        walls = [s.wall for s in v.samples]
        wps = per_sim(v)
        notes = sorted({s.note for s in v.samples if s.note})
        entry = {
            "wall_s": walls,
            "sim_s": [s.sim for s in v.samples],
            "wall": summary(walls),
            "sim_per_wall": summary([1.0 / w for w in wps]),
            "us_per_step": summary([w * dt * 1e6 for w in wps]),
            "x_floor": summary([w / f for w, f in zip(wps, floor, strict=False)]),
            "note": "; ".join(notes),
        }
        part_names = v.samples[0].parts.keys()
        if part_names:
            entry["parts_s"] = {p: summary([s.parts[p] for s in v.samples]) for p in part_names}
        extra_names = v.samples[0].extra.keys()
        if extra_names:
            entry["extra"] = {p: summary([s.extra[p] for s in v.samples]) for p in extra_names}
        if v.name in BUDGETS:
            # same settings as the baseline, so the same simulated time: compare whole calls
            ratios = [w / r for w, r in zip(walls, norec_setup, strict=False)]
            entry["x_no_recording"] = summary(ratios)
            entry["x_no_recording"]["of_medians"] = statistics.median(walls) / statistics.median(norec_setup)
            entry["budget"] = BUDGETS[v.name]
            entry["within_budget"] = entry["x_no_recording"]["median"] <= BUDGETS[v.name]
        out[v.name] = entry
    # The compiled plugin against the built-in of the same work (PD; its gravity term is a
    # copy of G^(q), which the nominal model computes for every controller), paired per round.
    built_in = per_sim(by_name[norec("pd")])
    out[COMPILED_PLUGIN]["x_built_in"] = summary(
        [w / b for w, b in zip(per_sim(by_name[COMPILED_PLUGIN]), built_in, strict=False)]
    )
    # What ARHFPC's law and model cost over PD's, per tick, in floor steps (the rest of a tick
    # is the same in both), and the closed form's loop against the RNE's, paired per round.
    arhfpc = per_sim(by_name[norec("arhfpc")])
    for name in (norec("arhfpc"), NOREC_CF):
        out[name]["over_pd_floor_steps"] = summary(
            [(w - b) / f for w, b, f in zip(per_sim(by_name[name]), built_in, floor, strict=True)]
        )
    out[NOREC_CF]["x_rne"] = summary([w / a for w, a in zip(per_sim(by_name[NOREC_CF]), arhfpc, strict=True)])
    return out


# ---------------------------------------------------------------- output


def loop_table(stats: dict, duration: float, rounds: int) -> str:
    header = ("variant", "sim-s/wall-s", "min", "max", "µs/step", "min", "max", "x floor", "min", "max")
    rows = []
    for name, e in stats.items():
        sp, us, xf = e["sim_per_wall"], e["us_per_step"], e["x_floor"]
        rows.append(
            (
                name,
                f"{sp['median']:.3f}",
                f"{sp['min']:.3f}",
                f"{sp['max']:.3f}",
                f"{us['median']:.1f}",
                f"{us['min']:.1f}",
                f"{us['max']:.1f}",
                f"{xf['median']:.2f}",
                f"{xf['min']:.2f}",
                f"{xf['max']:.2f}",
            )
        )
    widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(len(header))]

    def line(r) -> str:  # type: ignore[no-untyped-def]
        return "  ".join(
            str(c).ljust(w) if i == 0 else str(c).rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=False))
        )

    out = [
        f"closed loop, {duration:g} s simulated per run, 1 ms steps, median/min/max over {rounds} interleaved rounds",
        "(x floor: wall time per simulated second / the floor's, paired per round)",
        "",
        line(header),
        line(["-" * w for w in widths]),
    ]
    out += [line(r) for r in rows]
    for name, e in stats.items():
        if e["note"]:
            sim = e["sim_s"][0]
            out.append(f"  note: {name}: {e['note']} -- its rates are over the {sim:g} simulated s it reached")
    out += ["", "targets (issue 12): x floor, median"]
    for name, target in TARGETS.items():
        xf = stats[name]["x_floor"]["median"]
        out.append(f"  {name:<34} {xf:6.2f}x  target {target}x: {'met' if xf <= target else 'NOT MET'}")
    x = stats[COMPILED_PLUGIN]["x_built_in"]
    out.append(
        f"  {COMPILED_PLUGIN} / {norec('pd')}: median {x['median']:.3f}x (min {x['min']:.3f}, max {x['max']:.3f})"
        f"  target {PLUGIN_TARGET}x: {'met' if x['median'] <= PLUGIN_TARGET else 'NOT MET'}"
    )
    out += ["", "targets (issue 24): x floor, median"]
    for name, target in TARGETS_24.items():
        xf = stats[name]["x_floor"]["median"]
        out.append(f"  {name:<40} {xf:6.2f}x  target {target}x: {'met' if xf <= target else 'NOT MET'}")
    for name in (norec("arhfpc"), NOREC_CF):
        x = stats[name]["over_pd_floor_steps"]
        out.append(
            f"  {name}: ARHFPC's cost over PD's per tick, in floor steps: median {x['median']:.3f}"
            f" (min {x['min']:.3f}, max {x['max']:.3f})"
        )
    x = stats[NOREC_CF]["x_rne"]
    out.append(f"  {NOREC_CF} / {norec('arhfpc')}: median {x['median']:.3f}x (min {x['min']:.3f}, max {x['max']:.3f})")
    out += [
        "",
        "recording overhead: wall time of the whole call / 'arhfpc no recording (incl. setup)', paired per round",
    ]
    for name in BUDGETS:
        e = stats[name]
        x = e["x_no_recording"]
        verdict = "within" if e["within_budget"] else "OVER"
        out.append(
            f"  {name:<20} median {x['median']:.3f}x  (min {x['min']:.3f}, max {x['max']:.3f}; "
            f"ratio of medians {x['of_medians']:.3f})  budget {e['budget']}x: {verdict}"
        )
    out += ["", "where the time goes (median seconds per run):"]
    for name, e in stats.items():
        if "parts_s" in e:
            parts = ", ".join(f"{p} {v['median']:.3f}" for p, v in e["parts_s"].items())
            out.append(f"  {name:<34} total {e['wall']['median']:.3f}: {parts}")
    for name, e in stats.items():
        if "extra" in e and "mcap_bytes" in e["extra"]:
            sizes = ", ".join(f"{k} {v['median'] / 1e6:.2f} MB" for k, v in e["extra"].items())
            out.append(f"  {name:<34} file sizes: {sizes}")
    return "\n".join(out)


def machine_info() -> dict:
    info = {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor() or _cpu_model(),
        "cpu_count": os.cpu_count(),
        "python": sys.version.split()[0],
        "python_implementation": platform.python_implementation(),
    }
    if hasattr(os, "sched_getaffinity"):
        info["cpus_usable"] = len(os.sched_getaffinity(0))
    return info


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return ""


def load() -> list[float] | None:
    return list(os.getloadavg()) if hasattr(os, "getloadavg") else None


# ---------------------------------------------------------------- grid, full compare, profile


def bench_grid(grid_duration: float, jobs_values: list[int], tmp: Path, overrides: dict | None = None) -> list[dict]:
    n_runs = len(CONTROLLERS) * len(SCENARIOS)
    results = []
    for jobs in jobs_values:
        folder = tmp / f"grid_jobs{jobs}"
        command = f"bench_loop run_compare --duration {grid_duration:g} --jobs {jobs}"
        gc.collect()
        t0 = time.perf_counter()
        rows, _table, figures = run_compare(
            list(CONTROLLERS),
            list(SCENARIOS),
            dict(overrides or {}, duration=grid_duration),
            folder,
            GridOptions(jobs=jobs),
            command,
        )
        wall = time.perf_counter() - t0
        statuses = sorted({r["status"] for r in rows})
        faults = [f"s{r['scenario']} {r['controller']}: {r['reason']}" for r in rows if r["status"] != "completed"]
        run_walls = [float(r["wall_time"]) for r in rows]
        results.append(
            {
                "jobs": jobs,
                "runs": n_runs,
                "run_duration_s": grid_duration,
                "wall_s": wall,
                "runs_per_minute": n_runs / wall * 60.0,
                "sum_run_loop_wall_s": sum(run_walls),
                "figures": len(figures),
                "statuses": statuses,
                "not_completed": faults,
            }
        )
        shutil.rmtree(folder, ignore_errors=True)
    return results


def grid_table(results: list[dict]) -> str:
    out = [
        f"compare grid: {len(CONTROLLERS)} controllers x {len(SCENARIOS)} scenarios, "
        f"{results[0]['run_duration_s']:g} s per run, run_compare (recording, tables and figures included)"
    ]
    for r in results:
        out.append(
            f"  jobs {r['jobs']}: {r['wall_s']:.1f} s wall, {r['runs_per_minute']:.1f} runs/minute "
            f"(sum of the runs' simulate() clocks {r['sum_run_loop_wall_s']:.1f} s; "
            f"{r['figures']} figures; status {', '.join(r['statuses'])})"
        )
    for reason in results[0]["not_completed"]:
        out.append(f"  not completed (ended early, so it took less than {results[0]['run_duration_s']:g} s): {reason}")
    if len(results) > 1:
        out.append(
            f"  speed-up jobs {results[-1]['jobs']} / jobs {results[0]['jobs']}: "
            f"{results[0]['wall_s'] / results[-1]['wall_s']:.2f}x"
        )
    return "\n".join(out)


def puma_contact_command() -> list[str]:
    script = Path(sys.executable).with_name("puma-contact")
    return [str(script)] if script.exists() else [sys.executable, "-m", "puma_contact"]


def bench_full_compare(tmp: Path, jobs: int = 2, duration: float = 30.0) -> dict:
    folder = tmp / "full_compare"
    cmd = puma_contact_command() + ["compare", "--duration", f"{duration:g}", "--jobs", str(jobs), "--out", str(folder)]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    shutil.rmtree(folder, ignore_errors=True)
    n_runs = len(CONTROLLERS) * len(SCENARIOS)
    result = {
        "command": " ".join(cmd[:1] + cmd[1:-2]),
        "returncode": proc.returncode,
        "wall_s": wall,
        "runs": n_runs,
        "runs_per_minute": n_runs / wall * 60.0,
    }
    if proc.returncode != 0:
        result["stderr_tail"] = proc.stderr[-2000:]
    return result


def profile(controller: str, duration: float, overrides: dict | None = None, top: int = 25) -> str:
    settings = resolve(overrides=dict(overrides or {}, controller=controller, duration=duration))
    experiment = Experiment(settings)
    profiler = cProfile.Profile()
    t0 = time.perf_counter()
    profiler.enable()
    try:
        result = experiment.simulate(keep_rows=False)
    finally:
        profiler.disable()
    wall = time.perf_counter() - t0
    buf = io.StringIO()
    stats = pstats.Stats(profiler, stream=buf)
    stats.sort_stats("tottime").print_stats(top)
    head = (
        f"cProfile: {controller}, scenario 1, {duration:g} s simulated, simulate(keep_rows=False) "
        f"took {wall:.2f} s under the profiler ({result.ticks} ticks, {result.status}"
        f"{': ' + result.reason if result.reason else ''}); top {top} by tottime"
    )
    return head + "\n" + buf.getvalue().rstrip()


# ---------------------------------------------------------------- main


def results_table(reports: list[dict]) -> str:
    """x floor, median (min-max over rounds), per variant and result file, with the targets;
    then each file's full compare, if it has one."""

    def cell(stat: dict) -> str:
        x = stat["x_floor"]
        return f"{x['median']:.2f}x ({x['min']:.2f}-{x['max']:.2f})"

    heads = [f"{r['config']['duration_s']:g} s runs ({r['config']['rounds']} rounds)" for r in reports]
    lines = ["| variant | " + " | ".join(heads) + " | target |", "|---" * (len(reports) + 2) + "|"]
    for name in reports[0]["config"]["order"]:
        if name == FLOOR:
            continue
        cells = [cell(r["loop"][name]) if name in r["loop"] else "" for r in reports]
        target = f"{TARGETS[name]:g}x" if name in TARGETS else ""
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {target} |")
    for r in reports:
        if r.get("full_compare"):
            full = r["full_compare"]
            lines.append(
                f"\n`compare --duration 30 --jobs 2` (12 runs, figures included): {full['wall_s']:.1f} s wall "
                f"(target < 20 s); load average before {r['load_average']['before'][0]:.2f}."
            )
    return "\n".join(lines)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--duration", type=float, default=5.0, help="simulated seconds per run (default 5)")
    p.add_argument("--rounds", type=int, default=5, help="interleaved rounds, >= 5 recommended (default 5)")
    p.add_argument("--warmup", type=int, default=1, help="untimed rounds first (imports, caches; default 1)")
    p.add_argument(
        "--json",
        type=Path,
        default=DEFAULT_JSON,
        metavar="PATH",
        help="write the results here (default benchmarks/results/bench_loop.json)",
    )
    p.add_argument(
        "--grid",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also time the compare grid at jobs 1 and 2 (default on; --no-grid to skip)",
    )
    p.add_argument("--grid-duration", type=float, default=2.0, help="simulated seconds per grid run (default 2)")
    p.add_argument("--grid-jobs", default="1,2", help="comma-separated jobs values for the grid (default 1,2)")
    p.add_argument(
        "--full-compare",
        action="store_true",
        help="also time `puma-contact compare --duration 30 --jobs 2` as a subprocess",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="setting override for every closed-loop run (as puma-contact --set; default: none)",
    )
    p.add_argument(
        "--profile",
        choices=CONTROLLERS,
        metavar="CONTROLLER",
        help="only: cProfile one closed-loop simulate() of CONTROLLER, print the top 25 by tottime",
    )
    p.add_argument(
        "--table",
        nargs="+",
        type=Path,
        metavar="JSON",
        help="only: print the markdown table of benchmarks/README.md from these result files",
    )
    args = p.parse_args(argv)
    if args.rounds < 1 or args.warmup < 0 or args.duration <= 0 or args.grid_duration <= 0:
        p.error("--rounds >= 1, --warmup >= 0, durations > 0")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    overrides = dict(parse_override(text) for text in args.set)
    if args.profile:
        print(profile(args.profile, args.duration, overrides))
        return 0
    if args.table:
        print(results_table([json.loads(path.read_text()) for path in args.table]))
        return 0

    started = _dt.datetime.now().astimezone()
    load_before = load()
    print(
        f"bench_loop {started:%Y-%m-%d %H:%M:%S %Z}: {args.duration:g} s per run, {args.rounds} rounds "
        f"(+{args.warmup} warm-up), load average {load_before}",
        flush=True,
    )
    with tempfile.TemporaryDirectory(prefix="bench_loop_") as tmpdir:
        tmp = Path(tmpdir)
        variants = make_variants(args.duration, tmp, overrides)
        for r in range(-args.warmup, args.rounds):
            t0 = time.perf_counter()
            for v in variants:
                sample = v.run(r + args.warmup)
                if r >= 0:
                    v.samples.append(sample)
            label = "warm-up" if r < 0 else f"round {r + 1}/{args.rounds}"
            print(f"  {label}: {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
        dt = resolve(overrides=overrides)["dt"]
        stats = analyse(variants, dt)
        print()
        print(loop_table(stats, args.duration, args.rounds))

        grid = None
        if args.grid:
            jobs_values = [int(j) for j in args.grid_jobs.split(",") if j.strip()]
            print(f"\n  grid at jobs {jobs_values} ...", file=sys.stderr, flush=True)
            grid = bench_grid(args.grid_duration, jobs_values, tmp, overrides)
            print()
            print(grid_table(grid))

        full = None
        if args.full_compare:
            print("\n  full compare (12 runs x 30 s, jobs 2) ...", file=sys.stderr, flush=True)
            full = bench_full_compare(tmp)
            print()
            print(
                f"full compare: `{full['command']}`: {full['wall_s']:.1f} s wall, "
                f"{full['runs_per_minute']:.1f} runs/minute, exit code {full['returncode']}"
                + (" (a run ended with a fault or was lost)" if full["returncode"] == 3 else "")
            )

    report = {
        "date": started.isoformat(timespec="seconds"),
        "benchmark": "benchmarks/bench_loop.py",
        "argv": sys.argv[1:] if argv is None else argv,
        "config": {
            "duration_s": args.duration,
            "overrides": overrides,
            "dt_s": dt,
            "steps_per_run": round(args.duration / dt),
            "rounds": args.rounds,
            "warmup_rounds": args.warmup,
            "order": [v.name for v in variants],
            "statistic": "median over rounds; min and max over rounds",
            "ratios": "paired per round (same round's floor / no-recording run)",
        },
        "machine": machine_info(),
        "load_average": {"before": load_before, "after": load()},
        "versions": recording.library_versions(),
        "loop": stats,
        "recording_overhead": {
            name: {
                **stats[name]["x_no_recording"],
                "budget": BUDGETS[name],
                "within_budget": stats[name]["within_budget"],
            }
            for name in BUDGETS
        },
        "grid": grid,
        "full_compare": full,
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(report, indent=2) + "\n")
    print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
