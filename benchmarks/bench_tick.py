"""Where a controller tick's time goes: its compiled parts, each timed alone, against the floor.

Every part runs N times in one compiled loop (the package's own compiled functions, called
from a harness compiled here), at N states sampled around the plate sweep's start pose; the
floor is MuJoCo stepping the experiment scene by itself, `mj_step(m, d, nstep=N)`. Parts and
floor are interleaved over rounds and each part's time per call is divided by the same
round's floor time per step (paired); the table gives median, min and max over the rounds.
The whole closed loop (`Experiment(...).simulate()`, ARHFPC and PD, N ticks of 1 ms) runs in
the same rounds, so the controller's share of a loop tick is its tick's time over its loop's.
ARHFPC and its nominal model's parts run twice: with MuJoCo's passes (`nominal = "rne"`, the
default) and with the closed form (`nominal = "closed_form"`, robot/closed_form.py).

    python benchmarks/bench_tick.py [--ticks N] [--rounds R]
"""

from __future__ import annotations

import argparse
import gc
import statistics
import sys
import time
from collections.abc import Callable

import mujoco
import numpy as np
from numba import njit

from puma_contact.control import make_controller
from puma_contact.control.compiled import controller_advance, controller_compute
from puma_contact.control.parts.linalg import matvec
from puma_contact.control.parts.rbf import rbf_features
from puma_contact.experiment.loop import Experiment
from puma_contact.plant.plant import TIME, after_step, apply_disturbances, apply_slip, apply_wall
from puma_contact.robot.mjc import ccall
from puma_contact.robot.model import load_scene_model
from puma_contact.robot.nominal import nominal_bias, nominal_coriolis, nominal_update
from puma_contact.settings import resolve
from puma_contact.tasks.tasks import make_task


@njit(cache=True)
def _update(fns, nom, qs, qds):
    for k in range(qs.shape[0]):
        nominal_update(fns, nom, qs[k], qds[k])


@njit(cache=True)
def _bias(fns, nom, qs, qds):
    for k in range(qs.shape[0]):
        nom.qvel[:] = qds[k]
        nominal_bias(fns, nom)


@njit(cache=True)
def _coriolis(fns, nom, qs, qds):
    out = np.empty(3)
    for k in range(qs.shape[0]):
        nominal_coriolis(fns, nom, qds[k], out)


@njit(cache=True)
def _rbf(centres, width, weights, zs):
    features = np.empty(centres.shape[0])
    network = np.empty(weights.shape[0])
    for k in range(zs.shape[0]):
        rbf_features(zs[k], centres, width, features)
        matvec(weights, features, network)


@njit(cache=True)
def _plant(fns, pl, n, stages):
    """n physics steps of the plant at zero torque: MuJoCo's two stages, plus (stages) the
    disturbances before them, the slip and the wall between, the sensor after."""
    for _ in range(n):
        if stages:
            apply_disturbances(pl)
        ccall(fns.step1, (pl.m, pl.d))
        if stages:
            apply_slip(fns, pl)
            apply_wall(pl)
        ccall(fns.step2, (pl.m, pl.d))
        if stages:
            after_step(pl)
        else:
            pl.scalars[TIME] += pl.dt


@njit(cache=True)
def _stage(fns, pl, n, which):
    """One of the plant's own stages n times at one state (after a step1)."""
    ccall(fns.step1, (pl.m, pl.d))
    for _ in range(n):
        if which == 0:
            apply_disturbances(pl)
        else:
            apply_slip(fns, pl)


@njit(cache=True)
def _tick(fns, nom, par, st, qs, qds, q_d, tcp_d):
    zero = np.zeros(3)
    out = np.empty(3)
    for k in range(qs.shape[0]):
        controller_compute(fns, nom, par, st, qs[k], qds[k], 5.0, q_d, zero, zero, tcp_d, 10.0, out)
        controller_advance(fns, nom, par, st, out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ticks", type=int, default=5000)
    p.add_argument("--rounds", type=int, default=5)
    args = p.parse_args(argv)
    n = args.ticks
    rng = np.random.default_rng(1)
    s = resolve()
    q0 = make_task(s).initial_q()
    qs = q0 + rng.uniform(-0.05, 0.05, (n, 3))
    qds = rng.uniform(-0.5, 0.5, (n, 3))
    model = load_scene_model()
    data = mujoco.MjData(model)

    def floor() -> float:
        mujoco.mj_resetData(model, data)
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, nstep=n)
        return time.perf_counter() - t0

    kinds = {"arhfpc": {}, "pd": {}, "arhfpc closed_form": {"nominal": "closed_form"}}
    controllers = {
        k: make_controller(resolve(overrides={"controller": k.split()[0], **extra})) for k, extra in kinds.items()
    }
    arh = controllers["arhfpc"]
    fns, nom = arh.nominal.fns, arh.nominal.arrays
    closed = controllers["arhfpc closed_form"].nominal.arrays
    arh.nominal.update(q0, np.zeros(3))
    tcp_d = arh.nominal.tcp.copy()
    par = arh.params
    zs = rng.uniform(-1.0, 1.0, (n, 12))

    def on_plant(harness, arg) -> Callable[[], None]:  # type: ignore[no-untyped-def]
        """harness(fns, arrays, n, arg) on a fresh plant at q0 (construction included)."""

        def run() -> None:
            p = Experiment(s).plant
            p.reset(q0)
            harness(p.fns, p.arrays, n, arg)

        return run

    def tick(kind: str) -> Callable[[], None]:
        c = controllers[kind]
        return lambda: _tick(c.nominal.fns, c.nominal.arrays, c.params, c.state, qs, qds, q0, tcp_d)

    def loop(kind: str) -> Callable[[], None]:
        settings = resolve(overrides={"controller": kind.split()[0], "duration": n * s["dt"], **kinds[kind]})
        return lambda: Experiment(settings).simulate(keep_rows=False)  # construction included

    parts: dict[str, Callable[[], None]] = {
        **{f"{k} closed loop, per tick": loop(k) for k in kinds},
        **{f"{k} tick (compute + advance)": tick(k) for k in kinds},
        "plant step: mj_step1 + mj_step2 alone": on_plant(_plant, False),
        "plant step: with disturbances, slip, wall, sensor": on_plant(_plant, True),
        "plant's apply_disturbances (tau_d, F_f, d, slip integral)": on_plant(_stage, 0),
        "plant's apply_slip (mul_m, 2 com_vel, RNE)": on_plant(_stage, 1),
        "nominal_update (M, G, TCP, J: 1 RNE)": lambda: _update(fns, nom, qs, qds),
        "nominal_coriolis C(q, q')v (2 RNE)": lambda: _coriolis(fns, nom, qs, qds),
        "one bias pass (com_vel + RNE)": lambda: _bias(fns, nom, qs, qds),
        "nominal_update, closed form": lambda: _update(fns, closed, qs, qds),
        "nominal_coriolis, closed form (2 h(x))": lambda: _coriolis(fns, closed, qs, qds),
        f"RBF features + W S ({len(par.centres)} nodes)": lambda: _rbf(
            par.centres, par.rbf_width, arh.state.weights, zs
        ),
    }
    for fn in parts.values():  # compile (or load) and warm
        fn()
    floor()
    ratios: dict[str, list[float]] = {k: [] for k in parts}
    floors = []
    for _ in range(args.rounds):
        gc.collect()
        f = floor()
        floors.append(f / n * 1e6)
        for key, fn in parts.items():
            t0 = time.perf_counter()
            fn()
            ratios[key].append((time.perf_counter() - t0) / f)
    print(f"floor: mj_step of the scene, median {statistics.median(floors):.2f} us/step over {args.rounds} rounds")
    print("| part, per call | x floor step median | min | max |")
    print("|---|---|---|---|")
    for key, rs in ratios.items():
        print(f"| {key} | {statistics.median(rs):.3f} | {min(rs):.3f} | {max(rs):.3f} |")
    print("the controller's share of a closed-loop tick (its tick / its loop's, paired per round):")
    for kind in kinds:
        ticks, loops = ratios[f"{kind} tick (compute + advance)"], ratios[f"{kind} closed loop, per tick"]
        shares = [c / lp for c, lp in zip(ticks, loops, strict=True)]
        print(f"  {kind}: median {statistics.median(shares):.2f} (min {min(shares):.2f}, max {max(shares):.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
