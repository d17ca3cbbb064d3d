#!/usr/bin/env python3
"""Mutation score of the pure modules with mutmut (3.x), one module at a time, outside CI.

    python tools/mutation.py                       # the default modules below
    python tools/mutation.py metrics settings      # some of them
    python tools/mutation.py tasks=tests/tasks/test_tasks.py   # any module, own tests
    python tools/mutation.py --control             # control/: hand-listed mutants, JIT on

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
    "metrics": ["tests/experiment/test_metrics.py"],
    "settings": [
        "tests/settings/test_settings_pinned.py",
        "tests/cli/test_cli_errors.py",
        "-k",
        "settings_pinned or toml or resolve_raises or parse_override or overflowing or scenario_true",
    ],
    "disturbances": ["tests/plant/test_disturbances.py", "tests/plant/test_plant_known.py"],
    "tasks": ["tests/tasks/test_tasks.py", "tests/tasks/test_tasks_known.py"],
}
DEFAULT = ("metrics", "settings", "disturbances", "tasks")
COPY = ("src", "tests", "experiments", "assets", "pyproject.toml", "README.md")


# Where each module's file is (the package's subfolders).
MODULE_FILES = {
    "metrics": "experiment/metrics",
    "settings": "settings",
    "disturbances": "plant/disturbances",
    "tasks": "tasks/tasks",
}


# control/ (parts and controllers): its compiled code calls MuJoCo through numba's `_ccall`
# intrinsic, which NUMBA_DISABLE_JIT cannot run (and tests/conftest.py compiles the loop), so
# mutmut cannot test it. Instead these hand-listed mutants, (area, file under
# src/puma_contact/control/, old text, new text, tests), are applied one at a time to the scratch
# copy .mutation/control/ and tested with the JIT on: the package drops its stale numba cache
# (_runtime/compile_cache.py), so each mutant is compiled afresh.
ARHFPC_TICKS = ["tests/control/test_arhfpc_parts.py", "-k", "arhfpc_ticks_by_hand"]
PARTS = "tests/control/test_arhfpc_parts.py"
HAND: list[tuple[str, str, str, str, list[str]]] = [
    (
        "parts",
        "parts/filters.py",
        "alpha[i] + (v[i] - alpha[i]) * decay",
        "v[i] + (alpha[i] - v[i]) * decay",
        [PARTS, "-k", "filter"],
    ),
    (
        "parts",
        "parts/filters.py",
        "(alpha[i] - v[i]) / time_constant",
        "(v[i] - alpha[i]) / time_constant",
        [PARTS, "-k", "filter"],
    ),
    ("parts", "parts/rbf.py", "zz - 2.0 * c * total + n * c * c", "zz - c * total + n * c * c", [PARTS, "-k", "rbf"]),
    ("parts", "parts/rbf.py", "/ (width * width)", "/ width", [PARTS, "-k", "rbf"]),
    (
        "parts",
        "parts/observers.py",
        "-gain[i] * (gamma[i] + psi_tau[i]) - gain[i] * d_hat[i]",
        "-gain[i] * (gamma[i] - psi_tau[i]) - gain[i] * d_hat[i]",
        [PARTS, "-k", "observer or mdo"],
    ),
    (
        "parts",
        "parts/observers.py",
        "-gain[i] * (x2[i] + d_hat[i])",
        "-gain[i] * (x2[i] - d_hat[i])",
        [PARTS, "-k", "observer or mdo"],
    ),
    (
        "parts",
        "parts/force.py",
        "return -(kp * error + ki * integral)",
        "return -(kp * error - ki * integral)",
        [PARTS, "tests/control/test_deviations.py", "-k", "fuzzy_pi or d4"],
    ),
    (
        "parts",
        "parts/force.py",
        "integral = integral + error * period",
        "integral = integral + error",
        [PARTS, "-k", "fuzzy_pi"],
    ),
    ("parts", "parts/hybrid.py", "out[2] = 0.0  # S1", "out[1] = 0.0  # S1", [PARTS, "-k", "pd_law"]),
    ("parts", "parts/saturation.py", "te = period * excess", "te = excess", [PARTS, "-k", "ads"]),
    (
        "parts",
        "parts/saturation.py",
        "ratio = min(ratio, limit[i] / abs(tau[i]))",
        "ratio = max(ratio, limit[i] / abs(tau[i]))",
        ["tests/control/test_variants.py", "-k", "scaled"],
    ),
    (
        "controllers",
        "pd.py",
        "-kp * x1_err[i] - kd * x1_err_rate[i]",
        "-kp * x1_err[i] + kd * x1_err_rate[i]",
        [PARTS, "-k", "pd_law"],
    ),
    (
        "controllers",
        "smc.py",
        "x1_err_rate[i] + ks1[i] * x1_err[i]",
        "x1_err_rate[i] - ks1[i] * x1_err[i]",
        [PARTS, "-k", "smc_law"],
    ),
    ("controllers", "smc.py", "- ks2[i] * np.sign(s[i])", "+ ks2[i] * np.sign(s[i])", [PARTS, "-k", "smc_law"]),
    (
        "controllers",
        "backstepping.py",
        "m_x2 += inertia[i, j] * (kb1[j] * x2[j])",
        "m_x2 += inertia[i, j] * x2[j]",
        [PARTS, "-k", "backstepping"],
    ),
    (
        "controllers",
        "arhfpc.py",
        "-k1[i] * x1_err[i] + qd_d[i] - d_hat[i]",
        "-k1[i] * x1_err[i] + qd_d[i] + d_hat[i]",
        ARHFPC_TICKS,
    ),
    ("controllers", "arhfpc.py", "- k2[i] * x2_err[i] + network[i]", "- k2[i] * x2_err[i] - network[i]", ARHFPC_TICKS),
    ("controllers", "arhfpc.py", "st.x2_err[i] = qd[i] - st.v[i]", "st.x2_err[i] = qd[i] - st.alpha[i]", ARHFPC_TICKS),
    (
        "controllers",
        "arhfpc.py",
        "tau_s[i] + par.ka[i] * st.theta[i]",
        "tau_s[i] - par.ka[i] * st.theta[i]",
        ARHFPC_TICKS,
    ),
    (
        "controllers",
        "arhfpc.py",
        "applied[i] - (st.tau_cmd[i] + st.force_torque[i])",
        "applied[i] - st.tau_cmd[i]",
        ARHFPC_TICKS,
    ),
    (
        "controllers",
        "arhfpc.py",
        "st.weights[i, j] += par.period * st.weight_rate[i, j]",
        "st.weights[i, j] += st.weight_rate[i, j]",
        ARHFPC_TICKS,
    ),
    (
        "controllers",
        "compiled.py",
        "out[i] = st.tau_cmd[i] + st.force_torque[i]  # (46)",
        "out[i] = st.tau_cmd[i]  # (46)",
        [PARTS, "-k", "pd_law"],
    ),
    (
        "controllers",
        "compiled.py",
        "st.x1_err_rate[i] = (q[i] - st.q_prev[i]) / par.period - qd_d[i]",
        "st.x1_err_rate[i] = qd[i] - qd_d[i]",
        [PARTS, "-k", "pd_law or arhfpc_ticks"],
    ),
    (
        "controllers",
        "compiled.py",
        "hold = saturated or st.force[MEASURED] <= 0.0",
        "hold = st.force[MEASURED] <= 0.0",
        ["tests/experiment/test_loop.py", "tests/control/test_variants.py", "-k", "windup or conditional"],
    ),
]


def _copy(work: Path) -> None:
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    for name in COPY:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, work / name, ignore=shutil.ignore_patterns("__pycache__", "*.mcap", "*.rrd"))
        else:
            shutil.copy2(src, work / name)


def run_hand(label: str) -> None:
    """Each HAND mutant in .mutation/control<label>/: applied, its tests run (niced), restored."""
    work = WORK / ("control" + label)
    _copy(work)
    env = dict(os.environ, PYTHONPATH=str(work / "src"))  # ahead of the editable install's path
    env.pop("NUMBA_DISABLE_JIT", None)

    def pytest(tests: list[str]) -> subprocess.CompletedProcess:
        # In-process tests only: the conftest's loop compilation serves the CLI subprocesses.
        command = [
            "nice",
            "-n",
            "10",
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-x",
            "-p",
            "no:cacheprovider",
            "--noconftest",
            *tests,
        ]
        return subprocess.run(command, cwd=work, env=env, capture_output=True, text=True)

    if pytest([PARTS, "tests/experiment/test_loop.py", "-k", "arhfpc_ticks or pd_law or ads_is_told"]).returncode != 0:
        sys.exit(f"mutation: the unmutated tests fail in {work}")
    score: dict[str, list[int]] = {}
    lines = []
    for area, file, old, new, tests in HAND:
        path = work / "src" / "puma_contact" / "control" / file
        text = path.read_text()
        if text.count(old) != 1:
            sys.exit(f"mutation: {file}: {old!r} is not there exactly once")
        path.write_text(text.replace(old, new))
        try:
            proc = pytest(tests)
        finally:
            path.write_text(text)
        killed = proc.returncode != 0
        score.setdefault(area, [0, 0])
        score[area][0] += killed
        score[area][1] += 1
        lines.append(f"{'killed' if killed else 'SURVIVED'} {file}: {old!r} -> {new!r}")
        print(lines[-1], flush=True)
    (work / "survivors.txt").write_text("\n".join(x for x in lines if x.startswith("SURVIVED")) + "\n")
    for area, (killed, total) in score.items():
        print(f"{area:14s} {killed:4d} / {total:4d} killed ({100 * killed / total:.1f} %)")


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
    _copy(work)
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
    parser.add_argument("--control", action="store_true", help="the hand-listed mutants of control/ (HAND)")
    args = parser.parse_args()
    if args.control:
        run_hand(args.label)
        return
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
