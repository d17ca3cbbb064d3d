"""Benchmark of the command line's start: wall time of short commands against `python -c pass`.

Every command runs as a subprocess of this process, with the same interpreter, interleaved
with the baseline (A B C ... A B C ...) over several rounds, so that load from other
processes falls on all alike. Each command's wall time is divided by the same round's
`python -c pass` (paired), then summarised as median, min and max over the rounds; the
absolute medians are printed too, for the targets of issue 24 (0.3 s for --version, --help
and settings, 1 s for `run --duration 0.1`, warm). One untimed round first warms the page
cache and the compiled loop's cache.

    python benchmarks/bench_startup.py [--rounds N] [--json PATH] [--only=--version,--help]

`info` and `run` are also divided by the same round's import floor (numpy, MuJoCo, numba and
its CPU target, which any simulating command loads first).

The commands run the puma_contact that this interpreter imports; with PYTHONPATH=OTHER/src
they run another checkout's (`--only` then spares its compile of the loop).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DEFAULT_JSON = Path(__file__).resolve().parent / "results" / "bench_startup.json"
BASELINE = "python -c pass"
# What any simulating command imports before its own code: numpy, MuJoCo, numba and numba's
# CPU target (its first use loads its registries; numba.np.arraymath's BLAS check imports
# scipy.linalg). `run` and `info` are also given over it.
IMPORT_FLOOR = "import floor"
FLOOR_CODE = (
    "import numpy, mujoco, numba\nfrom numba.core.registry import cpu_target\ncpu_target.target_context.refresh()"
)
OVER_FLOOR = ("info", "run --duration 0.1")
CLI = [sys.executable, "-m", "puma_contact"]
TARGETS = {"--version": 0.3, "--help": 0.3, "settings": 0.3, "run --duration 0.1": 1.0}


def commands(tmp: Path) -> dict[str, list[str]]:
    return {
        BASELINE: [sys.executable, "-c", "pass"],
        IMPORT_FLOOR: [sys.executable, "-c", FLOOR_CODE],
        "--version": [*CLI, "--version"],
        "--help": [*CLI, "--help"],
        "settings": [*CLI, "settings"],
        "info": [*CLI, "info"],
        "run --duration 0.1": [*CLI, "run", "--duration", "0.1", "--out", str(tmp / "x.mcap"), "--force"],
    }


def wall(argv: list[str], cwd: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, cwd=cwd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=10)
    p.add_argument("--json", type=Path, default=DEFAULT_JSON)
    p.add_argument("--only", help="comma-separated commands of the table to time (the baseline always runs)")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-startup-") as name:
        tmp = Path(name)
        cmds = commands(tmp)
        if args.only:
            keep = (BASELINE, IMPORT_FLOOR, *args.only.split(","))
            cmds = {k: v for k, v in cmds.items() if k in keep}
        for cmd in cmds.values():  # untimed: caches
            wall(cmd, tmp)
        times: dict[str, list[float]] = {k: [] for k in cmds}
        for _ in range(args.rounds):
            for key, cmd in cmds.items():
                times[key].append(wall(cmd, tmp))
    base = times[BASELINE]
    rows = {}
    print(f"| command | wall median [s] | x `{BASELINE}` median | min | max | target [s] |")
    print("|---|---|---|---|---|---|")
    for key, ts in times.items():
        ratios = [t / b for t, b in zip(ts, base, strict=True)]
        row = {
            "wall_median": statistics.median(ts),
            "ratio_median": statistics.median(ratios),
            "ratio_min": min(ratios),
            "ratio_max": max(ratios),
            "target": TARGETS.get(key),
        }
        rows[key] = row
        target = f"{row['target']:g}" if row["target"] else ""
        print(
            f"| `{key}` | {row['wall_median']:.3f} | {row['ratio_median']:.1f} | {row['ratio_min']:.1f} "
            f"| {row['ratio_max']:.1f} | {target} |"
        )
    floor = times[IMPORT_FLOOR]
    print(f"\n| command | x `{IMPORT_FLOOR}` median | min | max |\n|---|---|---|---|")
    for key in OVER_FLOOR:
        if key in times:
            ratios = [t / f for t, f in zip(times[key], floor, strict=True)]
            rows[key] |= {"floor_median": statistics.median(ratios), "floor_min": min(ratios), "floor_max": max(ratios)}
            print(f"| `{key}` | {statistics.median(ratios):.2f} | {min(ratios):.2f} | {max(ratios):.2f} |")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"rounds": args.rounds, "commands": rows}, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
