"""Where one recorded call spends its time: a timeline of its parts, per thread, and what
each thread's parts cost in wall and CPU time, against an unrecorded run.

Wraps the parts of `run_recorded` (setup, each compiled chunk, each sink's block, the
references and metrics of the sinks' thread, closing) with a timer (wall and the thread's
CPU clock), and the loop's two waits for the sinks' thread: handing a block over (its queue
is full) and taking the next chunk's references (computed there, behind the blocks queued
before). Runs a few ARHFPC calls recorded to MCAP and .rrd, interleaved with unrecorded
runs (`Experiment.simulate`, the baseline), and prints the last recorded call's parts in
order of their start, in ms from the call's start, then the sums per thread and part over
the recorded calls (median per call). The timers cost a few microseconds per part, not per
tick.

    python benchmarks/timeline.py                      # MCAP + rrd, 5 s
    python benchmarks/timeline.py --duration 30 --quiet  # only the sums
    python benchmarks/timeline.py --no-rrd             # MCAP only
    python benchmarks/timeline.py --rrd-batch-ticks 1000   # the .rrd sent block by block
"""

from __future__ import annotations

import argparse
import functools
import gc
import statistics
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

from puma_contact.experiment import loop, metrics, runner, sinks
from puma_contact.recording import recorder, rerun_log
from puma_contact.recording.targets import RerunTargets
from puma_contact.settings import resolve

PARTS = [
    (loop.Experiment, "__init__", "experiment setup"),
    (loop.Experiment, "_compiled_chunk", "chunk"),
    (loop.Experiment, "_references", "references"),
    (metrics.MetricsAccumulator, "update", "metrics"),
    (sinks.BackgroundSinks, "submit", "wait: hand a block over"),
    (recorder.McapRecorder, "__init__", "mcap setup"),
    (recorder.McapRecorder, "__call__", "mcap block"),
    (recorder.McapRecorder, "close", "mcap close"),
    (rerun_log.RerunSink, "__init__", "rrd setup"),
    (rerun_log.RerunSink, "_log_static", "rrd static scene"),
    (rerun_log.RerunSink, "_send", "rrd send"),
    (rerun_log.RerunSink, "close", "rrd close"),
    (runner, "_rrd_problem", "rrd read-back check"),
]


def timed(events: list, start: list, label: str, fn):
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            return fn(*args, **kwargs)
        finally:
            t1, c1 = time.perf_counter(), time.thread_time()
            events.append((threading.current_thread().name, label, t0 - start[0], t1 - start[0], c1 - c0))

    return wrapper


def task_cpu() -> dict[int, tuple[str, float]]:
    """CPU seconds of each of this process's threads (Rerun's own included), by thread id,
    from Linux's /proc (schedstat: nanoseconds on a CPU); {} elsewhere."""
    out = {}
    for task in Path("/proc/self/task").glob("*") if Path("/proc/self/task").exists() else []:
        try:
            name = (task / "comm").read_text().strip()
            out[int(task.name)] = (name, int((task / "schedstat").read_text().split()[0]) * 1e-9)
        except OSError:  # the thread ended
            continue
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=5.0, help="simulated seconds (default 5)")
    p.add_argument("--calls", type=int, default=4, help="calls of each kind; the last is printed (default 4)")
    p.add_argument("--rrd", action=argparse.BooleanOptionalAction, default=True, help="also save an .rrd")
    p.add_argument("--rrd-batch-ticks", type=int, help=f"ticks per Rerun send (default {rerun_log.SAVE_BATCH_TICKS})")
    p.add_argument("--quiet", action="store_true", help="only the sums, not the last call's timeline")
    args = p.parse_args()
    if args.rrd_batch_ticks:
        rerun_log.SAVE_BATCH_TICKS = args.rrd_batch_ticks
    events: list = []
    start = [0.0]
    for owner, name, label in PARTS:
        setattr(owner, name, timed(events, start, label, getattr(owner, name)))

    # the loop's wait for the references computed in the sinks' thread (or by itself)
    sinks.Ahead.result = timed(events, start, "wait: next references", sinks.Ahead.result)  # type: ignore[method-assign]
    worker = sinks.BackgroundSinks._work

    def work(self):  # the sinks' thread's whole CPU time
        c0 = time.thread_time()
        try:
            worker(self)
        finally:
            events.append((threading.current_thread().name, "(thread's CPU)", 0.0, 0.0, time.thread_time() - c0))

    sinks.BackgroundSinks._work = work  # type: ignore[method-assign]
    before_call: list[dict] = [{}]
    disconnect = rerun_log._disconnect

    def rerun_threads(rec, *args):  # Rerun's threads' CPU, before the stream closes and they end
        python = {t.native_id for t in threading.enumerate()}
        for tid, (name, cpu) in task_cpu().items():
            if tid not in python:
                events.append(
                    (f"rerun: {name}", "(thread's CPU)", 0.0, 0.0, cpu - before_call[0].get(tid, ("", 0.0))[1])
                )
        return disconnect(rec, *args)

    rerun_log._disconnect = rerun_threads
    settings = resolve(overrides={"duration": args.duration, "controller": "arhfpc"})
    calls: list[list] = []
    totals: dict[str, list[tuple[float, float]]] = defaultdict(list)
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(-1, args.calls):  # the first pair loads the compiled loop: not counted
            events.clear()
            gc.collect()
            start[0], c0 = time.perf_counter(), time.process_time()
            loop.Experiment(settings).simulate(keep_rows=False)
            totals["unrecorded"].append((time.perf_counter() - start[0], time.process_time() - c0))
            rerun = RerunTargets(save=str(Path(tmp) / f"{i}.rrd")) if args.rrd else None
            events.clear()
            gc.collect()
            before_call[0] = task_cpu()
            start[0], c0 = time.perf_counter(), time.process_time()
            runner.run_recorded(settings, Path(tmp) / f"{i}.mcap", rerun=rerun)
            totals["recorded"].append((time.perf_counter() - start[0], time.process_time() - c0))
            if i < 0:
                totals.clear()
            else:
                calls.append(list(events))
    if not args.quiet:
        print(f"{'thread':20s} {'part':24s} {'from':>7s} {'to':>7s} {'ms':>6s} {'cpu ms':>6s}")
        for thread, label, t0, t1, cpu in sorted(calls[-1], key=lambda e: e[2]):
            if t1 > 0:
                ms = f"{t0 * 1e3:7.1f} {t1 * 1e3:7.1f} {(t1 - t0) * 1e3:6.1f} {cpu * 1e3:6.1f}"
                print(f"{thread:20s} {label:24s} {ms}")
        print()
    sums: dict[tuple[str, str], list[tuple[int, float, float]]] = defaultdict(list)
    for call in calls:
        per: dict[tuple[str, str], list[float]] = defaultdict(lambda: [0, 0.0, 0.0])
        for thread, label, t0, t1, cpu in call:
            s = per[(thread, label)]
            s[0], s[1], s[2] = s[0] + 1, s[1] + t1 - t0, s[2] + cpu
        for key, s in per.items():
            sums[key].append((s[0], s[1], s[2]))
    mode = "MCAP + rrd" if args.rrd else "MCAP"
    print(f"ARHFPC, {args.duration:g} s simulated, {mode}; median over {args.calls} calls, per call:")
    print(f"{'thread':28s} {'part':24s} {'count':>5s} {'wall ms':>8s} {'cpu ms':>8s}")
    for (thread, label), values in sorted(sums.items()):
        count, wall, cpu = (statistics.median(v[k] for v in values) for k in range(3))
        print(f"{thread:28s} {label:24s} {count:5.0f} {wall * 1e3:8.1f} {cpu * 1e3:8.1f}")
    for kind, values in totals.items():
        wall, cpu = (statistics.median(v[k] for v in values) for k in range(2))
        print(f"{kind + ' call, whole':59s} {wall * 1e3:8.1f} {cpu * 1e3:8.1f}  (cpu: the process's)")
    ratio = [r[0] / u[0] for r, u in zip(totals["recorded"], totals["unrecorded"], strict=True)]
    cpu_ratio = [r[1] / u[1] for r, u in zip(totals["recorded"], totals["unrecorded"], strict=True)]
    print(
        f"recorded / unrecorded, paired per call: wall {statistics.median(ratio):.2f}x "
        f"({min(ratio):.2f}-{max(ratio):.2f}), CPU {statistics.median(cpu_ratio):.2f}x "
        f"({min(cpu_ratio):.2f}-{max(cpu_ratio):.2f})"
    )


if __name__ == "__main__":
    main()
