"""Where one recorded call spends its time: a timeline of its parts, per thread.

Wraps the parts of `run_recorded` (setup, each compiled chunk, each sink's block, the
references and metrics of the sinks' thread, closing) with a timer, runs a few 5 s ARHFPC
calls recorded to MCAP and .rrd, and prints the last one's parts in order of their start,
in ms from the call's start. The timers cost a few microseconds per part, not per tick.

    python benchmarks/timeline.py                      # MCAP + rrd, 5 s
    python benchmarks/timeline.py --no-rrd             # MCAP only
    python benchmarks/timeline.py --rrd-batch-ticks 1000   # the .rrd sent block by block
"""

from __future__ import annotations

import argparse
import functools
import gc
import tempfile
import threading
import time
from pathlib import Path

from puma_contact.experiment import loop, metrics, runner
from puma_contact.recording import recorder, rerun_log
from puma_contact.recording.targets import RerunTargets
from puma_contact.settings import resolve

PARTS = [
    (loop.Experiment, "__init__", "experiment setup"),
    (loop.Experiment, "_compiled_chunk", "chunk"),
    (loop.Experiment, "_references", "references"),
    (metrics.MetricsAccumulator, "update", "metrics"),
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
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            t1 = time.perf_counter()
            events.append((threading.current_thread().name, label, t0 - start[0], t1 - start[0]))

    return wrapper


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=5.0, help="simulated seconds (default 5)")
    p.add_argument("--calls", type=int, default=4, help="calls; the last one is printed (default 4)")
    p.add_argument("--rrd", action=argparse.BooleanOptionalAction, default=True, help="also save an .rrd")
    p.add_argument("--rrd-batch-ticks", type=int, help=f"ticks per Rerun send (default {rerun_log.SAVE_BATCH_TICKS})")
    args = p.parse_args()
    if args.rrd_batch_ticks:
        rerun_log.SAVE_BATCH_TICKS = args.rrd_batch_ticks
    events: list = []
    start = [0.0]
    for owner, name, label in PARTS:
        setattr(owner, name, timed(events, start, label, getattr(owner, name)))
    settings = resolve(overrides={"duration": args.duration, "controller": "arhfpc"})
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.calls):
            rerun = RerunTargets(save=str(Path(tmp) / f"{i}.rrd")) if args.rrd else None
            events.clear()
            gc.collect()
            start[0] = time.perf_counter()
            runner.run_recorded(settings, Path(tmp) / f"{i}.mcap", rerun=rerun)
            total = time.perf_counter() - start[0]
    print(f"{'thread':20s} {'part':20s} {'from':>7s} {'to':>7s} {'ms':>6s}")
    for thread, label, t0, t1 in sorted(events, key=lambda e: e[2]):
        print(f"{thread:20s} {label:20s} {t0 * 1e3:7.1f} {t1 * 1e3:7.1f} {(t1 - t0) * 1e3:6.1f}")
    print(f"total {total * 1e3:.1f} ms for {args.duration:g} s simulated")


if __name__ == "__main__":
    main()
