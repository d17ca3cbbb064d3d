"""Long-run memory check (a standalone script, not a test): does a long recorded run grow?

Runs one 600 s simulated PD run in this process with keep_rows=False, recording to a
temporary MCAP file (deleted afterwards), and samples the memory from the `progress`
callback of runner.run_recorded (called once per block, 1 s of simulated time at the
defaults): peak RSS (resource.getrusage ru_maxrss) and current RSS (VmRSS of
/proc/self/status). It prints a table at the checkpoints (default 60 s and 600 s of
simulated time) and the growth between the first and the last.

    python -m pip install ".[test]"                  # once, in any environment
    python benchmarks/long_run.py                    # about 2 min on one core
    python benchmarks/long_run.py --duration 120 --checkpoints 10,60,120 --controller arhfpc
    python benchmarks/long_run.py --serve-memory 256  # also served as --rerun-serve with that bound (MiB), no viewer

Linux only (/proc/self/status; ru_maxrss is in KiB there).
"""

from __future__ import annotations

import argparse
import resource
import socket
import sys
import tempfile
import time
from pathlib import Path

from puma_contact.experiment.runner import check_disk_space, run_recorded
from puma_contact.recording.targets import RerunTargets
from puma_contact.settings import parse_override, resolve


def current_rss_kib() -> int:
    """VmRSS of this process, KiB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError("no VmRSS in /proc/self/status")


def peak_rss_kib() -> int:
    """The peak resident set size of this process so far, KiB (Linux: ru_maxrss is in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=600.0, help="simulated seconds (default 600)")
    parser.add_argument("--checkpoints", default="60,600", help="simulated seconds to report at (default 60,600)")
    parser.add_argument("--controller", default="pd", help="controller (default pd)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="another setting")
    parser.add_argument(
        "--serve-memory", type=int, metavar="MIB", help="also serve the run to Rerun (a free port), with this bound"
    )
    args = parser.parse_args(argv)

    overrides = dict(parse_override(text) for text in args.set)
    overrides.update(controller=args.controller, duration=args.duration)
    settings = resolve(overrides=overrides)
    period = settings["control_period"]
    checkpoints = sorted(float(x) for x in args.checkpoints.split(",") if x.strip())
    if not checkpoints or checkpoints[-1] > args.duration:
        parser.error(f"--checkpoints must lie within --duration {args.duration:g}")

    samples: list[dict[str, float]] = []
    pending = list(checkpoints)
    start = time.perf_counter()

    with tempfile.TemporaryDirectory(prefix="puma-long-run-") as tmp:
        path = Path(tmp) / "long_run.mcap"
        check_disk_space(Path(tmp), args.duration)

        def sample(sim_time: float) -> None:
            samples.append(
                {
                    "sim": sim_time,
                    "wall": time.perf_counter() - start,
                    "peak": peak_rss_kib() / 1024,
                    "rss": current_rss_kib() / 1024,
                    "file": path.stat().st_size / 1e6 if path.exists() else 0.0,
                }
            )

        def progress(ticks: int) -> None:
            sim_time = ticks * period
            if sim_time == period * settings["recording"]["block_ticks"]:
                sample(sim_time)  # the baseline: first block written
            while pending and sim_time >= pending[0] - 1e-9:
                pending.pop(0)
                sample(sim_time)

        served = "" if args.serve_memory is None else f", served to Rerun with --rerun-serve-memory {args.serve_memory}"
        print(
            f"{args.controller} run of {args.duration:g} s simulated, keep_rows=False, recording to {path}{served}",
            file=sys.stderr,
        )
        rerun = None
        if args.serve_memory is not None:
            with socket.socket() as free:
                free.bind(("127.0.0.1", 0))
                port = free.getsockname()[1]
            rerun = RerunTargets(serve_port=port, serve_memory_mib=args.serve_memory)
        result = run_recorded(settings, path, keep_rows=False, progress=progress, rerun=rerun)
        if pending:  # a checkpoint not reached by a block boundary (e.g. a fault): sample at the end
            sample(result.sim_time)

    print(f"status: {result.status}" + (f" ({result.reason})" if result.reason else ""))
    print(
        f"{result.sim_time:g} s simulated in {result.wall_time:.1f} s wall "
        f"({result.sim_time / result.wall_time:.1f}x real time)"
    )
    print()
    print("| simulated [s] | wall [s] | peak RSS [MiB] | current RSS [MiB] | recording [MB] |")
    print("|---:|---:|---:|---:|---:|")
    for s in samples:
        print(f"| {s['sim']:.0f} | {s['wall']:.1f} | {s['peak']:.1f} | {s['rss']:.1f} | {s['file']:.1f} |")
    if len(samples) >= 2:
        a, b = samples[1] if len(samples) > 2 else samples[0], samples[-1]
        print()
        print(
            f"from {a['sim']:.0f} s to {b['sim']:.0f} s: peak RSS {b['peak'] - a['peak']:+.1f} MiB, "
            f"current RSS {b['rss'] - a['rss']:+.1f} MiB"
        )
    return 0 if result.status == "completed" else 1


if __name__ == "__main__":
    sys.exit(main())
