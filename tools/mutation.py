#!/usr/bin/env python3
"""Mutation score of the pure modules with mutmut (3.x), one module at a time, outside CI.

    python tools/mutation.py                       # the default modules below
    python tools/mutation.py metrics settings      # some of them
    python tools/mutation.py filters=tests/test_arhfpc_parts.py::test_filter   # any module, own tests

Each module runs in a scratch copy of the worktree (.mutation/<module>/, git-ignored) whose
pyproject.toml gets `only_mutate` = that module and the module's fast, in-process tests (a test
that starts `python -m puma_contact` imports the unmutated package, so it cannot kill anything).
NUMBA_DISABLE_JIT=1 makes numba-compiled functions plain Python, so mutmut can mutate them.
Prints killed / total per module and writes .mutation/<module>/survivors.txt (the diffs of the
survivors). See tools/README.md.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
WORK = ROOT / ".mutation"

# Module -> the tests that check it, fast and in-process (pytest node ids or files; "-k EXPR" allowed).
TESTS: dict[str, list[str]] = {
    "metrics": ["tests/test_metrics.py"],
    "settings": [
        "tests/test_settings_pinned.py",
        "tests/test_reliability.py",
        "-k",
        "settings_pinned or toml or resolve_raises or parse_override or overflowing or scenario_true",
    ],
    "disturbances": ["tests/test_disturbances.py", "tests/test_plant_known.py"],
    "tasks": ["tests/test_tasks.py", "tests/test_reference_trajectory.py", "tests/test_tasks_known.py"],
    "filters": ["tests/test_arhfpc_parts.py"],
    "rbf": ["tests/test_arhfpc_parts.py"],
    "observers": ["tests/test_arhfpc_parts.py", "tests/test_deviations.py"],
    "force": ["tests/test_arhfpc_parts.py", "tests/test_deviations.py"],
    "hybrid": ["tests/test_arhfpc_parts.py", "tests/test_deviations.py"],
    "saturation": ["tests/test_arhfpc_parts.py", "tests/test_loop.py"],
}
DEFAULT = ("metrics", "settings", "disturbances", "tasks")
COPY = ("src", "tests", "experiments", "assets", "pyproject.toml", "README.md")


# Where each module's file is (the package's subfolders).
MODULE_FILES = {
    "metrics": "experiment/metrics",
    "settings": "settings",
    "disturbances": "plant/disturbances",
    "tasks": "tasks/tasks",
    "filters": "control/parts/filters",
    "rbf": "control/parts/rbf",
    "observers": "control/parts/observers",
    "force": "control/parts/force",
    "hybrid": "control/parts/hybrid",
    "saturation": "control/parts/saturation",
}


def _module_path(module: str) -> str:
    path = f"src/puma_contact/{MODULE_FILES.get(module, module.replace('.', '/'))}.py"
    if not (ROOT / path).is_file():
        sys.exit(f"mutation: no module {path}")
    return path


def _toml_list(items: list[str]) -> str:
    return "[" + ", ".join(json.dumps(x) for x in items) + "]"


def _scratch(module: str, tests: list[str], label: str) -> Path:
    """A fresh copy of the worktree with a [tool.mutmut] table for this module."""
    work = WORK / (module + label)
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    for name in COPY:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, work / name, ignore=shutil.ignore_patterns("__pycache__", "*.mcap", "*.rrd"))
        else:
            shutil.copy2(src, work / name)
    pyproject = (work / "pyproject.toml").read_text()
    pyproject = re.sub(r"(?ms)^\[tool\.mutmut\].*?(?=^\[|\Z)", "", pyproject)  # ours replaces the repo's
    pyproject += (
        "\n[tool.mutmut]\n"
        'source_paths = ["src"]\n'
        f"only_mutate = {_toml_list([_module_path(module)])}\n"
        'also_copy = ["experiments", "assets", "README.md"]\n'
        f"pytest_add_cli_args_test_selection = {_toml_list(tests)}\n"
        # "-n 0": mutmut runs the tests itself, not in pytest-xdist workers
        'pytest_add_cli_args = ["-q", "-x", "-p", "no:cacheprovider", "-n", "0"]\n'
    )
    (work / "pyproject.toml").write_text(pyproject)
    return work


def _counts(work: Path) -> dict[str, int]:
    subprocess.run([sys.executable, "-m", "mutmut", "export-cicd-stats"], cwd=work, check=True, capture_output=True)
    return json.loads((work / "mutants" / "mutmut-cicd-stats.json").read_text())


def _survivors(work: Path) -> str:
    listing = subprocess.run(
        [sys.executable, "-m", "mutmut", "results"], cwd=work, capture_output=True, text=True, check=True
    ).stdout
    names = [line.split(":")[0].strip() for line in listing.splitlines() if ":" in line]
    diffs = [
        subprocess.run([sys.executable, "-m", "mutmut", "show", n], cwd=work, capture_output=True, text=True).stdout
        for n in names
    ]
    return listing + "\n" + "\n".join(diffs)


def run(module: str, tests: list[str], jobs: int, label: str) -> dict[str, int]:
    work = _scratch(module, tests, label)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONDONTWRITEBYTECODE="1")
    proc = subprocess.run(
        [sys.executable, "-m", "mutmut", "run", "--max-children", str(jobs)],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
    )
    (work / "mutmut.log").write_text(proc.stdout + proc.stderr)
    if proc.returncode != 0:
        sys.exit(f"mutation: mutmut failed on {module}, see {work / 'mutmut.log'}")
    counts = _counts(work)
    (work / "survivors.txt").write_text(_survivors(work))
    return counts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("modules", nargs="*", help="module names, or module=test[,test...]")
    parser.add_argument("--jobs", type=int, default=2, help="mutants tested in parallel (default 2)")
    parser.add_argument("--label", default="", help="suffix of the scratch folder (.mutation/<module><label>/)")
    args = parser.parse_args()
    total = {"killed": 0, "total": 0}
    for spec in args.modules or DEFAULT:
        module, _, tests = spec.partition("=")
        selection = tests.split(",") if tests else TESTS.get(module)
        if not selection:
            sys.exit(f"mutation: no tests known for {module}; give them as {module}=tests/test_x.py")
        c = run(module, selection, args.jobs, args.label)
        folder = WORK / (module + args.label)
        # Killed: a test failed, or the mutant hung past mutmut's timeout (a real infinite loop).
        killed = c["killed"] + c.get("timeout", 0)
        counted = c["total"] - c.get("skipped", 0) - c.get("not_checked", 0)
        total["killed"] += killed
        total["total"] += counted
        print(
            f"{module:14s} {killed:4d} / {counted:4d} killed ({100 * killed / max(counted, 1):.1f} %)  "
            f"survived {c['survived']}, no tests {c.get('no_tests', 0)}  -> {folder / 'survivors.txt'}"
        )
    print(
        f"{'all':14s} {total['killed']:4d} / {total['total']:4d} killed "
        f"({100 * total['killed'] / max(total['total'], 1):.1f} %)"
    )


if __name__ == "__main__":
    main()
