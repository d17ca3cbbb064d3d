"""Regenerate docs/results.md: run the commands it quotes, then write their outputs into it.

    python tools/results.py                  # about 15 minutes on 2 cores
    python tools/results.py --duration 5     # a quick look (the numbers then differ)

Nothing in docs/results.md is typed by hand: every table is a command's own output file
(table.md, the sweep CSV, feasibility.json), and every cell of the claims table is computed
here from those files and the recordings, by the rule printed beside the table.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from puma_contact.recording.readback import read_recording

ROOT = Path(__file__).resolve().parent.parent
SETTINGS = {  # name: (title, extra command-line options)
    "paper_sim": ("the paper's own simulation (`--config paper_sim`)", ["--config", "paper_sim"]),
    "plate": ("the physical plate above (the default)", []),
    "table": ("the physical table below (`--config table`)", ["--config", "table"]),
}
SWEEP = [0.0, 0.1, 0.25, 0.5, 1.0]


REUSE = False  # --reuse: outputs already in the work folder are not made again


def sh(args: list[str], log: list[str]) -> str:
    """Run a puma-contact command from the repository root, keep its command line for the
    document (paths relative to the root)."""
    args = [a.removeprefix(f"{ROOT}/") for a in args]
    command = "puma-contact " + " ".join(args)
    log.append(command)
    out = args[args.index("--out") + 1] if "--out" in args else None
    if REUSE and out is not None and (ROOT / out).exists():
        return ""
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


def claim_observer(folder: Path) -> str:
    rec = read_recording(folder / "s1_arhfpc.mcap")
    a = rec.arrays()
    late = a["t"] >= 1.0
    err = np.sqrt(np.mean((a["d"][late] - a["d_hat"][late]) ** 2))
    size = np.sqrt(np.mean(a["d"][late] ** 2))
    verdict = "holds" if err <= 0.2 * size else "refuted"
    return f"{verdict}: RMS d-d^ {err:.3g} of RMS d {size:.3g} rad/s ({100 * err / size:.0f} %)"


def largest_step(folder: Path, controller: str) -> float:
    """The largest 1 ms change of the applied torque, as a share of the joint's limit."""
    limit = np.array([50.0, 50.0, 30.0])
    a = read_recording(folder / f"s1_{controller}.mcap").arrays()
    return float((np.abs(np.diff(a["tau"], axis=0)) / limit).max())


def claim_continuous(d1: Path, d0: Path) -> str:
    at1, at0 = largest_step(d1, "arhfpc"), largest_step(d0, "arhfpc")
    verdict = "holds" if at1 <= 0.1 else "refuted"
    return (
        f"{verdict}: largest 1 ms step of the applied torque {100 * at1:.0f} % of its limit "
        f"(SMC {100 * largest_step(d1, 'smc'):.0f} %; at d_scale 0: {100 * at0:.0f} %)"
    )


def claim_network(on: dict, off: dict, folder: Path) -> str:
    a = read_recording(folder / "s2_arhfpc.mcap").arrays()
    network = float(np.abs(a["network"]).max())
    i_on, i_off = num(on, "i_rse"), num(off, "i_rse")
    verdict = "holds" if i_on < 0.99 * i_off else "refuted"
    return f"{verdict}: I_RSE {i_on:.3g} with the network, {i_off:.3g} without; max \\|W^T S\\| {network:.2g} N m"


def claim_bounded(rows: list[dict]) -> str:
    mine = [r for r in rows if r["controller"] == "arhfpc"]
    faults = [r for r in mine if r["status"] != "completed"]
    worst = max(max(num(r, f"max_tau{i}") for i in (1, 2, 3)) for r in mine)
    verdict = "holds" if not faults and worst <= 500.0 else "refuted"
    return f"{verdict}: max \\|tau_cmd\\| {worst:.3g} N m" + (
        f"; {len(faults)} of 3 runs ended in a fault" if faults else ""
    )


def claim_force(row: dict, row0: dict, two_sided: bool) -> str:
    rms, lost = num(row, "force_rms"), num(row, "contact_lost_time")
    ok = rms <= 2.0 and (two_sided or lost == 0)
    text = f"force RMS error {rms:.3g} N after 2 s" + ("" if two_sided else f", contact lost {lost:.3g} s")
    return f"{'holds' if ok else 'refuted'}: {text} (at d_scale 0: {num(row0, 'force_rms'):.3g} N)"


CLAIMS = [
    (
        "ARHFPC has the smallest I_RSE in scenarios 1, 2 and 3 (Table 4)",
        "smallest I_RSE (68) of the four controllers in each scenario at d_scale 1",
    ),
    ("The MDO tracks d quickly (Fig. 2)", "RMS of d - d^ after 1 s at most 20 % of RMS d, scenario 1, d_scale 1"),
    (
        "ARHFPC's control input is continuous (Figs. 5 and 10)",
        "no 1 ms step of the applied torque larger than 10 % of the joint's limit, scenario 1, d_scale 1",
    ),
    (
        "The network's compensation helps under large disturbances (V.B)",
        "I_RSE in scenario 2 at least 1 % below the same run with the network off (`--set arhfpc.adaptation_gain=0`)",
    ),
    ("All signals stay bounded (IV)", "all three ARHFPC runs complete without a fault, max |tau_cmd| <= 500 N m"),
    (
        "The force follows lambda_d",
        "ARHFPC, scenario 1, d_scale 1: force RMS error after 2 s <= 2 N and, on a one-sided wall, no contact loss",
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
    out = {"feasibility": feasibility, "folders": {}}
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
        f"|theta| never exceeds {theta.max():.3g} (omega = 0.01), so tau_a = Ka theta stays within "
        f"{np.abs(a1['tau_a']).max():.3g} N m: the auxiliary system cannot take the excess away.",
        f"- The network (10)-(12) with the printed inputs: its largest basis value has a median of "
        f"{np.median(a1['basis_max']):.3g} at d_scale 1 and {np.median(a0['basis_max']):.3g} at d_scale 0; "
        f"max |W^T S| is {np.abs(a1['network']).max():.3g} N m at d_scale 1 and the median |W^T S| of joint 2 "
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
                cell = claim_continuous(d1, r["folders"]["d0"])
            elif title.startswith("The network"):
                cell = claim_network(
                    pick(rows, controller="arhfpc", scenario=2),
                    pick(rows_of(r["folders"]["off"]), controller="arhfpc", scenario=2),
                    d1,
                )
            elif title.startswith("All signals"):
                cell = claim_bounded(rows)
            else:
                cell = claim_force(
                    pick(rows, controller="arhfpc", scenario=1),
                    pick(rows_of(r["folders"]["d0"]), controller="arhfpc", scenario=1),
                    name == "paper_sim",
                )
            row.append(cell)
        row.append(rule)
        table.append(row)
    return table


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


def document(results: dict, logs: dict, duration: float, started: str) -> str:
    parts = [
        "# Results",
        "",
        f"Made by `python tools/results.py --duration {duration:g}` on {started} (2-core machine); every table",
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
            f"Feasibility: d_max = {f['d_max']:g}; worst margin limit - |tau*| at d_scale 1 per joint "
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
        sweep = r["folders"]["sweep"]
        csv_name = next(sweep.glob("sweep_*.csv")).name
        parts += ["### d_scale sweep, scenario 1", "", f"From `{csv_name}` (d_max is drawn on the figures):", ""]
        with (sweep / csv_name).open() as fcsv:
            data = list(csv.DictReader(fcsv))
        keys = ["controller", "value", "status", "i_rse", "force_rms", "contact_lost_time", "saturation_share"]
        parts += [markdown_table(keys, [[row.get(k, "") for k in keys] for row in data]), ""]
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--work", type=Path, default=ROOT / "recordings" / "results")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "results.md")
    parser.add_argument(
        "--reuse", action="store_true", help="keep the outputs already in --work (only rewrite the document)"
    )
    args = parser.parse_args()
    global REUSE
    REUSE = args.reuse
    if args.work.exists() and not args.reuse:
        shutil.rmtree(args.work)
    started = time.strftime("%Y-%m-%d")
    results, logs = {}, {}
    for name, (_, extra) in SETTINGS.items():
        logs[name] = []
        results[name] = run_setting(name, extra, args.work, args.duration, args.jobs, logs[name])
    logs["variants"] = []
    results["variants"] = run_variants(args.work, args.duration, args.jobs, logs["variants"])
    args.out.write_text(document(results, logs, args.duration, started))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
