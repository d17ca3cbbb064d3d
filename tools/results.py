"""Regenerate docs/results.md: run the commands it quotes, then write their outputs into it.

    python tools/results.py                  # about 15 minutes on 2 cores, plus the tunes
    python tools/results.py --duration 5     # a quick look (the numbers then differ)
    python tools/results.py --reuse          # from the outputs already in recordings/results: the grids
                                             # only redraw their tables and figures (--resume), no run
    python tools/results.py --only-tuned --work /tmp/t --duration 1 --tune-trials 4 --tune-duration 1

The tunes: every controller in every setting gets the same budget (--tune-trials of
--tune-duration s, 12 tunes of 40 trials of 10 s by default: 480 trials, about 10 minutes at
benchmarks/bench_tune.py's rate), then a compare with its best gains. --only-tuned runs only
those into --work and prints their tables (the Table 1 columns need the full run's compares).

Nothing in docs/results.md is typed by hand: every table is a command's own output file
(table.md, the sweep CSV, feasibility.json), and every cell of the claims table is computed
here from those files and the recordings, by the rule printed beside the table.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from puma_contact.grid.compare import PERCENT
from puma_contact.grid.feasibility import ideal_tracker
from puma_contact.recording.readback import read_recording
from puma_contact.settings import resolve

ROOT = Path(__file__).resolve().parent.parent
SETTINGS = {  # name: (title, extra command-line options)
    "paper_sim": ("the paper's own simulation (`--config paper_sim`)", ["--config", "paper_sim"]),
    "plate": ("the physical plate above (the default)", []),
    "table": ("the physical table below (`--config table`)", ["--config", "table"]),
}
SWEEP = [0.0, 0.1, 0.25, 0.5, 1.0]
CONTROLLERS = ("arhfpc", "pd", "smc", "backstepping")
TUNE_SEED = 0  # every controller's tune: the same budget and seed (issue 29)


DOCUMENT = ROOT / "docs" / "results.md"
REUSE = False  # --reuse: outputs already in the work folder are not made again (grids only redraw)


def sh(args: list[str], log: list[str]) -> str:
    """Run a puma-contact command from the repository root, keep its command line for the
    document (paths relative to the root)."""
    args = [a.removeprefix(f"{ROOT}/") for a in args]
    command = "puma-contact " + " ".join(args)
    log.append(command)
    out = args[args.index("--out") + 1] if "--out" in args else None
    if REUSE and out is not None and (ROOT / out).exists():
        if args[0] not in ("compare", "sweep"):
            return ""
        args = [*args, "--resume"]  # runs nothing again, redraws the tables and figures in this version's format
    print(f"$ {command}", file=sys.stderr, flush=True)
    done = subprocess.run([sys.executable, "-m", "puma_contact", *args], capture_output=True, text=True, cwd=ROOT)
    if done.returncode not in (0, 3):
        raise SystemExit(f"{command} failed ({done.returncode}): {done.stderr.strip()[-500:]}")
    return done.stdout


def rows_of(folder: Path) -> list[dict]:
    with (folder / "results.csv").open() as f:
        return list(csv.DictReader(f))


def num(row: dict, key: str) -> float:
    try:
        return float(row[key])
    except (TypeError, ValueError):
        return math.nan


def pick(rows: list[dict], **match) -> dict:
    for r in rows:
        if all(str(r.get(k)) == str(v) for k, v in match.items()):
            return r
    raise KeyError(match)


# ---------------------------------------------------------------- the claims


def claim_smallest_i_rse(rows: list[dict]) -> str:
    wins, notes = 0, []
    for s in (1, 2, 3):
        scenario = [r for r in rows if r["scenario"] == str(s)]
        mine = pick(scenario, controller="arhfpc")
        others = [r for r in scenario if r["controller"] != "arhfpc" and r["status"] == "completed"]
        best = min(others, key=lambda r: num(r, "i_rse"))
        if mine["status"] == "completed" and num(mine, "i_rse") < num(best, "i_rse"):
            wins += 1
        else:
            notes.append(f"s{s}: {best['controller']} {num(best, 'i_rse'):.3g} vs {num(mine, 'i_rse'):.3g}")
    verdict = "holds" if wins == 3 else "refuted"
    return f"{verdict}: smallest in {wins}/3" + (f" ({'; '.join(notes)})" if notes else "")


def ideal_observer(d: np.ndarray, start: np.ndarray, gain: np.ndarray, period: float) -> np.ndarray:
    """The printed MDO (31) with a perfect model, on the recorded d: d^' = L (d' - d^) (D2),
    stepped as the controller steps it (forward Euler per control period) from its own start."""
    out = np.empty_like(d)
    out[0] = start
    for k in range(len(d) - 1):
        out[k + 1] = out[k] + gain * (d[k + 1] - d[k]) - period * gain * out[k]
    return out


def claim_observer(folder: Path) -> str:
    rec = read_recording(folder / "s1_arhfpc.mcap")
    a = rec.arrays()
    s = rec.settings
    gain = np.array(s["arhfpc.observer_gain"], dtype=float)
    ideal = ideal_observer(a["d"], a["d_hat"][0], gain, s["control_period"])
    late = a["t"] >= 1.0
    rms = lambda x: float(np.sqrt(np.mean(x[late] ** 2)))  # noqa: E731
    size, err, floor = rms(a["d"]), rms(a["d"] - a["d_hat"]), rms(a["d"] - ideal)
    excess = rms(a["d_hat"] - ideal)
    verdict = "holds" if excess <= 0.2 * size else "refuted"
    return (
        f"{verdict}: RMS d̂ - d̂_ideal {excess:.3g} rad/s, {100 * excess / size:.0f} % of RMS d {size:.3g} "
        f"(RMS d - d̂ {100 * err / size:.0f} %; the ideal observer's own floor {100 * floor / size:.0f} %)"
    )


def step_share(a: dict, limit: np.ndarray) -> tuple[float, float]:
    """(share of control ticks whose applied torque changes by more than 10 % of a joint's limit,
    the largest change as a share of the limit)."""
    steps = np.abs(np.diff(a["tau"], axis=0)) / limit
    return float(np.mean(steps.max(axis=1) > 0.1)), float(steps.max())


def claim_continuous(d1: Path, d0: Path, fast: dict[str, Path]) -> str:
    """The applied torque's steps per control tick at 1 kHz (the compare runs) and at 5 kHz
    (dt = control_period = 0.2 ms, the same runs otherwise): the method against the sampling."""
    limit = np.array(read_recording(d1 / "s1_arhfpc.mcap").settings["torque_limit"])
    shares = {}
    for label, path in (("1k_d1", d1 / "s1_arhfpc.mcap"), ("1k_d0", d0 / "s1_arhfpc.mcap"), *fast.items()):
        shares[label] = step_share(read_recording(path).arrays(), limit)
    verdict = "holds" if shares["1k_d1"][0] == 0.0 else "refuted"
    names = {"1k_d1": "1 kHz", "5k_d1": "5 kHz", "1k_d0": "1 kHz d_scale 0", "5k_d0": "5 kHz d_scale 0"}
    text = ", ".join(f"{name} {100 * shares[key][0]:.1f} %" for key, name in names.items())
    why = ""
    if verdict == "refuted" and shares["5k_d1"][0] == 0.0:
        why = "; why: the sampling (none at 5 kHz)"
    elif verdict == "refuted" and shares["1k_d0"][0] > 0.0 and shares["5k_d0"][0] > 0.0:
        why = "; why: the method (steps also without the mismatched disturbance, at 1 and at 5 kHz)"
    return f"{verdict}: ticks with a step over 10 % of the limit: {text}{why}"


def claim_network(on: dict, off: dict, folder: Path, normalised: tuple[dict, dict]) -> str:
    a = read_recording(folder / "s2_arhfpc.mcap").arrays()
    network = float(np.abs(a["network"]).max())
    i_on, i_off = num(on, "i_rse"), num(off, "i_rse")
    n_on, n_off = (num(r, "i_rse") for r in normalised)
    verdict = "holds" if i_on < 0.99 * i_off else "refuted"
    return (
        f"{verdict}: I_RSE {i_on:.3g} with the network, {i_off:.3g} without; max \\|Wᵀ S\\| {network:.2g} N m; "
        f"with normalised inputs (an active network): {n_on:.3g} with, {n_off:.3g} without"
    )


BOUNDED_SIGNALS = (("tau_cmd", "τ_cmd"), ("theta", "θ"), ("w_norm", "W"), ("d_hat", "d̂"))  # recorded signal, symbol


def claim_bounded(rows: list[dict], folder: Path) -> str:
    """Growth is evidence against boundedness: the late half's peak of each signal against the
    early half's (after the transient), over the three ARHFPC runs."""
    mine = [r for r in rows if r["controller"] == "arhfpc"]
    faults = [r for r in mine if r["status"] != "completed"]
    growth, peaks = 1.0, []
    for r in mine:
        a = read_recording(folder / r["recording"]).arrays()
        t = a["t"]
        middle = 0.5 * (2.0 + t[-1])
        early, late = (t >= 2.0) & (t < middle), t >= middle
        for key, name in BOUNDED_SIGNALS:
            size = np.abs(a[key]) if a[key].ndim == 1 else np.linalg.norm(a[key], axis=1)
            e, l_ = float(size[early].max()), float(size[late].max())
            growth = max(growth, l_ / max(e, 1e-12))
            if r["scenario"] == "1":
                peaks.append(f"{name} {e:.3g} -> {l_:.3g}")
    verdict = "holds" if not faults and growth <= 2.0 else "refuted"
    return f"{verdict}: largest late/early peak ratio {growth:.2g} (s1: {', '.join(peaks)})" + (
        f"; {len(faults)} of 3 runs ended in a fault" if faults else ""
    )


def claim_force(row: dict, row0: dict, two_sided: bool) -> str:
    rms = num(row, "force_rms")
    if two_sided:  # a spring that pulls is never left: report the time in tension
        ok = rms <= 2.0
        text = f"force RMS error {rms:.3g} N after 2 s, the spring pulls for {num(row, 'tension_time'):.3g} s"
    else:
        lost = num(row, "contact_lost_time")
        ok = rms <= 2.0 and lost == 0
        text = f"force RMS error {rms:.3g} N after 2 s, contact lost {lost:.3g} s"
    return f"{'holds' if ok else 'refuted'}: {text} (at d_scale 0: {num(row0, 'force_rms'):.3g} N)"


def why(cell: str, ideal: dict, d_max: float, task_decides: bool) -> str:
    """Where a refutation comes from: the task (for the claims on I_RSE and the force: exact
    tracking itself misses the force by more than 2 N), the limits (the task is infeasible at
    d_scale 1: d_max < 1), or, with neither, the method."""
    if not cell.startswith("refuted") or "why:" in cell:
        return cell
    causes = []
    if task_decides and float(ideal["force_rms"]) > 2.0:
        causes.append(f"the task (exact tracking: force RMS error {float(ideal['force_rms']):.3g} N)")
    if d_max < 1.0:
        causes.append(f"the limits (d_max {d_max:.3g})")
    return f"{cell}; why: {' and '.join(causes) if causes else 'the method'}"


CLAIMS = [
    (
        "ARHFPC has the smallest I_RSE in scenarios 1, 2 and 3 (Table 4)",
        "smallest I_RSE (68) of the four controllers in each scenario at d_scale 1, with Table 1's gains and with "
        "each controller's tuned ones (`puma-contact tune`: the same budget each, scenario 1, d_scale 1)",
    ),
    (
        "The MDO tracks d quickly (Fig. 2)",
        "RMS of d̂ - d̂_ideal after 1 s at most 20 % of RMS d, scenario 1, d_scale 1 (d the mismatched disturbance, "
        "d̂ the observer's estimate); d̂_ideal is the printed observer with a perfect model on the recorded d "
        "(D2: it passes L s/(s+L) d, so d - d̂_ideal is its floor)",
    ),
    (
        "ARHFPC's control input is continuous (Figs. 5 and 10)",
        "no control tick whose applied torque steps by more than 10 % of the joint's limit, scenario 1, d_scale 1, "
        "at 1 kHz; the same at 5 kHz (`--set dt=0.0002 --set control_period=0.0002`) separates the sampling",
    ),
    (
        "The network's compensation helps under large disturbances (V.B)",
        "I_RSE in scenario 2 at least 1 % below the same run with the network off (`--set arhfpc.adaptation_gain=0`); "
        "beside it the same pair with `--set arhfpc.rbf_inputs=normalised`",
    ),
    (
        "All signals stay bounded (IV)",
        "all three ARHFPC runs complete without a fault, and no peak of the commanded torque \\|τ_cmd\\|, the ADS "
        "state \\|θ\\|, the weights \\|W\\| or \\|d̂\\| in the "
        "second half after the transient more than twice the first half's",
    ),
    (
        "The force follows λ_d",
        "ARHFPC, scenario 1, d_scale 1: force RMS error after 2 s <= 2 N and, on a one-sided wall, no contact loss "
        "(a two-sided spring is never left: the time it pulls is given instead)",
    ),
]


# ---------------------------------------------------------------- the runs


def run_setting(name: str, extra: list[str], work: Path, duration: float, jobs: int, log: list[str]) -> dict:
    base = work / name
    common = ["--duration", f"{duration:g}", "--jobs", str(jobs), *extra]
    sh(
        ["feasibility", "--scenario", "1", "--duration", f"{duration:g}", *extra, "--out", str(base / "feasibility")],
        log,
    )
    feasibility = json.loads((base / "feasibility" / "feasibility.json").read_text())
    config = extra[extra.index("--config") + 1] if "--config" in extra else None
    # The compare tables' ideal-tracker row of scenario 1 at d_scale 1 (the same function).
    ideal = ideal_tracker(resolve(scenario=1, config=config, overrides={"duration": duration}))
    out = {"feasibility": feasibility, "folders": {}, "ideal": ideal}
    for label, more in (("d1", []), ("d0", ["--set", "d_scale=0"])):
        folder = base / f"compare_{label}"
        sh(["compare", *common, *more, "--out", str(folder)], log)
        out["folders"][label] = folder
    off = base / "network_off"
    sh(
        [
            "compare",
            "--controllers",
            "arhfpc",
            "--scenarios",
            "2",
            *common,
            "--set",
            "arhfpc.adaptation_gain=0",
            "--out",
            str(off),
        ],
        log,
    )
    out["folders"]["off"] = off
    for label, more in (("normalised_on", []), ("normalised_off", ["--set", "arhfpc.adaptation_gain=0"])):
        folder = base / label
        sh(
            ["compare", "--controllers", "arhfpc", "--scenarios", "2", *common, "--set", "arhfpc.rbf_inputs=normalised"]
            + [*more, "--out", str(folder)],
            log,
        )
        out["folders"][label] = folder
    fast = {}
    for label, more in (("5k_d1", []), ("5k_d0", ["--set", "d_scale=0"])):
        path = base / f"{label}.mcap"
        sh(
            ["run", "--controller", "arhfpc", "--scenario", "1", "--duration", f"{duration:g}", *extra, *more]
            + ["--set", "dt=0.0002", "--set", "control_period=0.0002", "--out", str(path)],
            log,
        )
        fast[label] = path
    out["fast"] = fast
    values = list(SWEEP)
    d_max = feasibility["d_max"]
    if d_max >= 0.05:  # around the edge of what is possible
        values += [round(d_max * f, 3) for f in (0.5, 0.9, 1.1, 1.5)]
    values = sorted(set(values))
    sweep = base / "sweep"
    sh(
        [
            "sweep",
            "--param",
            "d_scale",
            "--values",
            ",".join(f"{v:g}" for v in values),
            "--scenario",
            "1",
            *common,
            "--out",
            str(sweep),
        ],
        log,
    )
    out["folders"]["sweep"] = sweep
    return out


def run_tuned(name: str, extra: list[str], work: Path, duration: float, jobs: int, log: list[str], budget) -> dict:
    """Every controller tuned with the same budget (scenario 1, d_scale 1: the setting's
    defaults), then compared with its best gains in the three scenarios at `duration`."""
    trials, tune_duration = budget
    out = {}
    for c in CONTROLLERS:
        folder = work / name / f"tune_{c}"
        sh(
            ["tune", "--controller", c, "--trials", str(trials), "--duration", f"{tune_duration:g}"]
            + ["--seed", str(TUNE_SEED), "--jobs", str(jobs), "--record", "none", *extra, "--out", str(folder)],
            log,
        )
        best, compare = folder / "best.toml", work / name / f"tuned_{c}"
        if best.exists():  # no best when no trial completed
            sh(
                ["compare", "--controllers", c, "--config", str(best), "--duration", f"{duration:g}"]
                + ["--jobs", str(jobs), "--out", str(compare)],
                log,
            )
        out[c] = compare if best.exists() else None
    return out


def tuned_rows(tuned: dict) -> list[dict] | None:
    """The tuned compares' rows of every controller; None if a controller has none."""
    if any(folder is None for folder in tuned.values()):
        return None
    return [r for folder in tuned.values() for r in rows_of(folder)]


def tuned_table(paper: Path | None, tuned: dict) -> str:
    """Table 1 gains beside each controller's tuned gains, per scenario: I_RSE and what the
    tuned optimum gives up (the joints' RMS errors, the force RMS error)."""
    paper_rows = rows_of(paper) if paper is not None and (paper / "results.csv").exists() else []
    header = ["controller", "scenario", "I_RSE Table 1", "I_RSE tuned", "RMS e1, e2, e3 [rad] Table 1"]
    header += ["RMS e1, e2, e3 [rad] tuned", "force RMS [N] Table 1", "force RMS [N] tuned", "tuned status"]

    def cells(row: dict | None) -> tuple[str, str, str]:
        if row is None:
            return "n/a", "n/a", "n/a"
        errors = ", ".join(f"{num(row, k):.3g}" for k in ("rms_e1", "rms_e2", "rms_e3"))
        return f"{num(row, 'i_rse'):.4g}", errors, f"{num(row, 'force_rms'):.3g}"

    lines = []
    for c, folder in tuned.items():
        rows = rows_of(folder) if folder is not None else []
        for s in (1, 2, 3):
            mine = next((r for r in rows if r["scenario"] == str(s)), None)
            before = next((r for r in paper_rows if r["controller"] == c and r["scenario"] == str(s)), None)
            (i0, e0, f0), (i1, e1, f1) = cells(before), cells(mine)
            status = "no trial completed" if folder is None else (mine or {}).get("status", "n/a")
            lines.append([c, str(s), i0, i1, e0, e1, f0, f1, status])
    return markdown_table(header, lines)


def given_up(paper: Path | None, tuned: dict) -> str:
    """What each tuned optimum gives up, in scenario 1: the RMS errors (joints, force) that are
    larger than with Table 1's gains, from the same rows as `tuned_table`."""
    paper_rows = rows_of(paper) if paper is not None and (paper / "results.csv").exists() else []
    said = []
    for c, folder in tuned.items():
        mine = next((r for r in rows_of(folder) if r["scenario"] == "1"), None) if folder is not None else None
        before = next((r for r in paper_rows if r["controller"] == c and r["scenario"] == "1"), None)
        if mine is None or before is None:
            said.append(f"{c}: no tuned result")
            continue
        worse = [
            f"{label} {num(before, key):.3g} -> {num(mine, key):.3g} {unit}"
            for key, label, unit in (
                ("rms_e1", "e1", "rad"),
                ("rms_e2", "e2", "rad"),
                ("rms_e3", "e3", "rad"),
                ("force_rms", "force", "N"),
            )
            if num(mine, key) > num(before, key)
        ]
        said.append(f"{c}: " + (", ".join(worse) if worse else "nothing (every RMS error is smaller)"))
    return "What the tuned optima give up in scenario 1 (RMS errors larger than with Table 1's gains): " + (
        "; ".join(said) + "."
    )


VARIANTS = [  # name, title, extra settings: each against the same runs without it
    ("contact", "ARHFPC's second preset (`contact`)", ["--set", "preset=contact"]),
    ("scaled", "saturation = scaled", ["--set", "saturation=scaled"]),
    ("conditional", "force_pi.anti_windup = conditional", ["--set", "force_pi.anti_windup=conditional"]),
    ("normalised", "arhfpc.rbf_inputs = normalised", ["--set", "arhfpc.rbf_inputs=normalised"]),
]


def run_variants(work: Path, duration: float, jobs: int, log: list[str]) -> dict:
    """The plate above, scenario 1, d_scale 1 and 0, with each variant."""
    out = {}
    for name, _, extra in VARIANTS:
        for label, more in (("d1", []), ("d0", ["--set", "d_scale=0"])):
            folder = work / "variants" / f"{name}_{label}"
            sh(
                [
                    "compare",
                    "--scenarios",
                    "1",
                    "--duration",
                    f"{duration:g}",
                    "--jobs",
                    str(jobs),
                    *extra,
                    *more,
                    "--out",
                    str(folder),
                ],
                log,
            )
            out[(name, label)] = folder
    return out


def findings(results: dict) -> list[str]:
    """Sentences computed from the default plate runs (scenario 1)."""
    d1, d0 = results["plate"]["folders"]["d1"], results["plate"]["folders"]["d0"]
    a1 = read_recording(d1 / "s1_arhfpc.mcap").arrays()
    a0 = read_recording(d0 / "s1_arhfpc.mcap").arrays()
    excess = np.abs(a1["tau_cmd"] - a1["tau"]).max(axis=1)
    theta = np.linalg.norm(a1["theta"], axis=1)
    pd = read_recording(d1 / "s1_pd.mcap").arrays()
    lost = pd["force"] <= 0
    return [
        f"- ADS (26), D19: in the default run (scenario 1, d_scale 1) ARHFPC's commanded torque exceeds a limit "
        f"on {100 * np.mean(excess > 0):.0f} % of the ticks, by a median {np.median(excess[excess > 0]):.3g} N m; "
        f"the auxiliary state's \\|θ\\| never exceeds {theta.max():.3g} (ω = 0.01), so τ_a = K_a θ stays within "
        f"{np.abs(a1['tau_a']).max():.3g} N m: the auxiliary system cannot take the excess away.",
        f"- The network (10)-(12) with the printed inputs: its largest basis value has a median of "
        f"{np.median(a1['basis_max']):.3g} at d_scale 1 and {np.median(a0['basis_max']):.3g} at d_scale 0; "
        f"max \\|Wᵀ S\\| is {np.abs(a1['network']).max():.3g} N m at d_scale 1 and the median \\|Wᵀ S\\| of joint 2 "
        f"{np.median(np.abs(a0['network'][:, 1])):.3g} N m at d_scale 0.",
        f"- Force-integral windup (D21): PD (scenario 1, d_scale 1) is out of contact on {100 * lost.mean():.0f} % of "
        f"the ticks; its force integral reaches {pd['force_integral'].min():.3g} N s and its commanded force has a "
        f"median of {np.median(pd['force_cmd'][lost]):.3g} N while the contact is lost.",
    ]


def claims(results: dict) -> list[list[str]]:
    table = []
    for title, rule in CLAIMS:
        row = [title]
        for name in SETTINGS:
            r = results[name]
            d1 = r["folders"]["d1"]
            rows = rows_of(d1)
            if title.startswith("ARHFPC has the smallest"):
                cell = claim_smallest_i_rse(rows)
            elif title.startswith("The MDO"):
                cell = claim_observer(d1)
            elif title.startswith("ARHFPC's control input"):
                cell = claim_continuous(d1, r["folders"]["d0"], r["fast"])
            elif title.startswith("The network"):
                cell = claim_network(
                    pick(rows, controller="arhfpc", scenario=2),
                    pick(rows_of(r["folders"]["off"]), controller="arhfpc", scenario=2),
                    d1,
                    tuple(rows_of(r["folders"][k])[0] for k in ("normalised_on", "normalised_off")),
                )
            elif title.startswith("All signals"):
                cell = claim_bounded(rows, d1)
            else:
                cell = claim_force(
                    pick(rows, controller="arhfpc", scenario=1),
                    pick(rows_of(r["folders"]["d0"]), controller="arhfpc", scenario=1),
                    name == "paper_sim",
                )
            task_decides = title.startswith(("ARHFPC has the smallest", "The force follows"))
            cell = why(cell, r["ideal"], r["feasibility"]["d_max"], task_decides)
            if title.startswith("ARHFPC has the smallest") and "tuned" in r:
                rows_tuned = tuned_rows(r["tuned"])
                cell += "; tuned: " + (
                    claim_smallest_i_rse(rows_tuned) if rows_tuned else "n/a (a tune found no gains)"
                )
            row.append(cell)
        row.append(rule)
        table.append(row)
    return table


def percent(text: str) -> str:
    """A share of ticks from a CSV (0-1), in % as the tables give it."""
    try:
        return f"{100 * float(text):.4g}"
    except ValueError:
        return text


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def copy_figures(folder: Path, prefix: str) -> list[str]:
    target = ROOT / "docs" / "figures" / "results"
    target.mkdir(parents=True, exist_ok=True)
    names = []
    for png in sorted(folder.glob("*.png")):
        name = f"{prefix}_{png.name}"
        shutil.copyfile(png, target / name)
        names.append(name)
    return names


def document(results: dict, logs: dict, duration: float, budget: tuple[int, float], started: str) -> str:
    trials, trial_s = budget  # in the command too: the tuned columns depend on it
    parts = [
        "# Results",
        "",
        f"Made by `python tools/results.py --duration {duration:g} --tune-trials {trials} --tune-duration {trial_s:g}`"
        f" on {started} (2-core machine); every table",
        "below is a command's own output, and the claims table is computed from those outputs by the",
        "rules in its last column (tools/results.py). Regenerate it with the same command.",
        "",
        "Feasibility (`puma-contact feasibility`, EXPERIMENT.md section 12) is necessary for exact",
        "tracking, not a bound on what a controller does once the limits are violated.",
        "",
        "## Which of the paper's claims hold",
        "",
        markdown_table(["claim (paper)", *[SETTINGS[n][0] for n in SETTINGS], "rule"], claims(results)),
        "",
        "d_max (the largest d_scale with every joint's torque within its limit along the path, scenario 1): "
        + ", ".join(f"{SETTINGS[n][0]}: {results[n]['feasibility']['d_max']:.3g}" for n in SETTINGS)
        + ".",
        "",
        "## What the runs show",
        "",
        *findings(results),
        "",
    ]
    for name, (title, _) in SETTINGS.items():
        r = results[name]
        f = r["feasibility"]
        parts += [f"## {title[0].upper()}{title[1:]}", ""]
        parts += ["Commands:", "", "```sh", *logs[name], "```", ""]
        parts += [
            f"Feasibility: d_max = {f['d_max']:g}; worst margin limit - \\|τ*\\| at d_scale 1 per joint "
            + ", ".join(f"{m:.2f} N m at {t:.2f} s" for m, t in zip(f["worst_margin"], f["worst_time"], strict=False))
            + ".",
            "",
        ]
        for label, text in (
            ("d1", "d_scale = 1 (the paper's disturbance)"),
            ("d0", "d_scale = 0 (no mismatched disturbance)"),
        ):
            table = (r["folders"][label] / "table.md").read_text().replace(f"{ROOT}/", "")
            parts += [f"### Compare at {text}", "", table.strip(), ""]
        if "tuned" in r:
            trials, tune_duration = r["budget"]
            parts += [
                "### Table 1 gains and tuned gains, d_scale = 1",
                "",
                f"Each controller tuned by `puma-contact tune` with the same budget ({trials} trials of "
                f"{tune_duration:g} s, scenario 1, d_scale 1, seed {TUNE_SEED}, minimising I_RSE), then compared "
                f"with its best gains (`--config tune_C/best.toml`, {duration:g} s) beside the runs above.",
                "",
                tuned_table(r["folders"]["d1"], r["tuned"]),
                "",
                given_up(r["folders"]["d1"], r["tuned"]),
                "",
            ]
        sweep = r["folders"]["sweep"]
        csv_name = next(sweep.glob("sweep_*.csv")).name
        parts += [
            "### d_scale sweep, scenario 1",
            "",
            f"From `{csv_name}` (d_max is drawn on the figures). sensor_model_rms is the RMS of the measured force "
            "less the wall's own spring force k_e * deflection after the transient, plate_inertia_rms the RMS of "
            "the plate's mass times its acceleration while pressed: the force the plate's inertia may put between "
            "them (0 for the spring environment, whose force is k_e * penetration by definition).",
            "",
        ]
        with (sweep / csv_name).open() as fcsv:
            data = list(csv.DictReader(fcsv))
        keys = ["controller", "value", "status", "i_rse", "force_rms", "contact_lost_time", "tension_time"]
        keys += ["saturation_share", "sensor_model_rms", "plate_inertia_rms"]
        header = [f"{k} [%]" if k in PERCENT else k for k in keys]
        cells = [[percent(row.get(k, "")) if k in PERCENT else row.get(k, "") for k in keys] for row in data]
        parts += [markdown_table(header, cells), ""]
        for png in copy_figures(sweep, f"{name}_sweep"):
            parts += [f"![{png}](figures/results/{png})", ""]
    parts += [
        "## Variants of the printed forms (the plate above, scenario 1)",
        "",
        "```sh",
        *logs["variants"],
        "```",
        "",
    ]
    for name, title, _ in VARIANTS:
        for label, text in (("d1", "d_scale = 1"), ("d0", "d_scale = 0")):
            table = (results["variants"][(name, label)] / "table.md").read_text().replace(f"{ROOT}/", "")
            parts += [f"### {title}, {text}", "", table.strip(), ""]
    return "\n".join(parts) + "\n"


README_BEGIN, README_END = "<!-- results: begin -->", "<!-- results: end -->"


def headline(table: list[list[str]]) -> list[str]:
    """Five lines for the top of the README: what the tool shows about the paper, from the
    claims table: each claim's verdict per setting, with the cause of a refutation."""
    lines = []
    for row in table[:3] + table[4:6]:
        parts = []
        for i, name in enumerate(SETTINGS):
            cell, _, tuned = row[1 + i].partition("; tuned: ")
            verdict = cell.split(":")[0] + (f", tuned {tuned.split(':')[0]}" if tuned else "")
            cause = cell.split("why: ")[1] if "why: " in cell else ""
            cause = re.sub(r"\s*\([^)]*\)", "", cause).replace("the ", "")  # the causes, without their numbers
            parts.append(f"{name} {verdict}" + (f" ({cause})" if cause else ""))
        lines.append(f"- **{row[0]}**: {'; '.join(parts)} ([why](docs/results.md#which-of-the-papers-claims-hold))")
    return lines


def write_headline(lines: list[str]) -> None:
    readme = ROOT / "README.md"
    text = readme.read_text()
    start, end = text.index(README_BEGIN) + len(README_BEGIN), text.index(README_END)
    readme.write_text(text[:start] + "\n" + "\n".join(lines) + "\n" + text[end:])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--work", type=Path, default=ROOT / "recordings" / "results")
    parser.add_argument("--out", type=Path, default=DOCUMENT)
    parser.add_argument(
        "--reuse",
        action="store_true",
        help="keep the outputs already in --work: grids only redraw their tables and figures (--resume), "
        "then the document is rewritten",
    )
    parser.add_argument("--tune-trials", type=int, default=40, help="every controller's tune budget: trials")
    parser.add_argument("--tune-duration", type=float, default=10.0, help="and simulated seconds per trial")
    parser.add_argument(
        "--only-tuned", action="store_true", help="run only the tunes and their compares into --work, print the tables"
    )
    args = parser.parse_args()
    global REUSE
    REUSE = args.reuse
    if args.work.exists() and not args.reuse:
        shutil.rmtree(args.work)
    started = time.strftime("%Y-%m-%d")
    results, logs = {}, {}
    budget = (args.tune_trials, args.tune_duration)
    if args.only_tuned:
        for name, (title, extra) in SETTINGS.items():
            tuned = run_tuned(name, extra, args.work, args.duration, args.jobs, [], budget)
            print(f"## {title}\n\n{tuned_table(args.work / name / 'compare_d1', tuned)}\n")
        return 0
    for name, (_, extra) in SETTINGS.items():
        logs[name] = []
        results[name] = run_setting(name, extra, args.work, args.duration, args.jobs, logs[name])
        results[name]["tuned"] = run_tuned(name, extra, args.work, args.duration, args.jobs, logs[name], budget)
        results[name]["budget"] = budget
    logs["variants"] = []
    results["variants"] = run_variants(args.work, args.duration, args.jobs, logs["variants"])
    args.out.write_text(document(results, logs, args.duration, budget, started))
    print(f"wrote {args.out}", file=sys.stderr)
    if args.out == DOCUMENT:  # the README's headline speaks of docs/results.md only
        write_headline(headline(claims(results)))
        print("wrote the README's headline", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
