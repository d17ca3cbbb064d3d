"""`compare` and `sweep`: grids of runs, their tables and figures."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from puma_contact import settings as settings_mod
from puma_contact.control.kinds import KINDS
from puma_contact.grid.backends import (
    NO_RESULT,
    Cell,
    ResultsLog,
    check_stop,
    fmt,
    map_in_processes,
    rows_to_csv,
    run_grid,
    write_atomic,
)
from puma_contact.grid.feasibility import d_max_for, ideal_tracker
from puma_contact.grid.figures import scenario_figures, sweep_figures
from puma_contact.settings import Settings

SWEEP_METRICS = ("i_rse", "force_rms", "force_max", "saturation_share", "contact_lost_time", "rms_e2")
DIAGNOSTICS = (
    ("i_rse", "I_RSE"),
    ("i_rse_joint", "I_RSE joint part [rad]"),
    ("i_rse_force", "I_RSE force part [N]"),
    ("rms_e1", "RMS e1 [rad]"),
    ("rms_e2", "RMS e2 [rad]"),
    ("rms_e3", "RMS e3 [rad]"),
    ("force_rms", "force RMS err [N]"),
    ("force_max", "force max err [N]"),
    ("settling_time", "settling [s]"),
    ("saturation_share", "saturated ticks [%]"),
    ("limit_share", "ticks at a joint stop [%]"),
    ("observer_rms", "RMS d - d^ [rad/s]"),
    ("contact_lost", "contact lost"),
    ("contact_lost_time", "time lost [s]"),
    ("tension_time", "spring pulls [s]"),
    ("sensor_model_rms", "RMS force - k_e δ [N]"),
    ("plate_inertia_rms", "RMS plate inertia [N]"),
)
MODEL_FREE = {k.name for k in KINDS if k.model_free}  # no nominal model: the model error (7) cannot reach them
PERCENT = ("saturation_share", "limit_share")  # shares of ticks (0-1 in the CSVs), in % in the tables
RESULTS_CSV = "results.csv"
IDEAL = "ideal tracker"  # the reference row of exact joint tracking (feasibility.ideal_tracker)


@dataclass(frozen=True)
class GridOptions:
    """How a grid runs: backend, parallelism, resumption and repeats."""

    jobs: int = 1
    backend: str = "local"
    scheduler: str | None = None
    resume: bool = False
    repeat: int = 1
    rrd: bool = False
    figure_format: str = "png"
    figures: bool = True  # False: the tables and recordings only (drawing is most of a short grid's time)
    force: bool = False  # replace the recordings already in the folder


def _repeated(
    label: dict[str, Any], overrides: dict[str, Any], stem: str, folder: Path, options: GridOptions
) -> list[Cell]:
    """One cell, or `repeat` cells with seeded disturbance phases (disturbance_seed = 1..N)."""
    if options.repeat <= 1:
        return [Cell(label, overrides, folder / f"{stem}.mcap", options.rrd, options.force)]
    return [
        Cell(
            dict(label, repeat=r),
            dict(overrides, disturbance_seed=r + 1),
            folder / f"{stem}_r{r}.mcap",
            options.rrd,
            options.force,
        )
        for r in range(options.repeat)
    ]


def resumable(cells: list[Cell], folder: Path) -> int:
    """How many of the cells --resume would skip: their row and recording are already in the folder."""
    log = ResultsLog(folder / RESULTS_CSV)
    if not log.rows:
        return 0
    return sum(log.trusted(cell, cell.settings_hash()) for cell in cells)


def compare_cells(
    controllers: list[str], scenarios: list[int], overrides: dict[str, Any], folder: Path, options: GridOptions
) -> list[Cell]:
    cells = []
    for scenario in scenarios:
        for controller in controllers:
            o = dict(overrides, controller=controller, scenario=scenario)
            label = {"controller": controller, "scenario": scenario}
            cells += _repeated(label, o, f"s{scenario}_{controller}", folder, options)
    return cells


def _aggregate(rows: list[dict[str, Any]], key: str) -> tuple[float, float]:
    values = np.array([float(r[key]) for r in rows if r["status"] == "completed"], dtype=float)
    if len(values) == 0:
        return math.nan, math.nan
    return float(values.mean()), float(values.std(ddof=1)) if len(values) > 1 else math.nan  # one value: no spread


def _cell_text(rows: list[dict[str, Any]], key: str, failed_as_status: bool = False) -> str:
    """One table entry: the value (mean ± std over repeats) of completed runs, shares in %.

    A run that ended early keeps the metrics of the part it ran; with failed_as_status
    (the I_RSE table) it shows its status instead, since a shorter run is not comparable."""
    failed = [r for r in rows if r["status"] not in ("completed", "reference")]
    if key in PERCENT:
        rows = [dict(r, **{key: _percent(r[key])}) for r in rows]
    if len(rows) == 1:
        r = rows[0]
        if failed and failed_as_status:
            return f"{r['status']}: {r['reason']}"
        if key == "contact_lost" and r[key] not in (True, False) and r["status"] not in NO_RESULT:
            return "not assessed"  # the run ended within the grace time
        return fmt(r[key])
    mean, spread = _aggregate(rows, key)
    text = fmt(mean) if math.isnan(spread) else f"{fmt(mean)} ± {fmt(spread, 2)}"
    return text + (f" ({len(failed)} of {len(rows)} failed)" if failed else "")


def _percent(value: Any) -> Any:
    """A share as %: numbers (also those read back from a CSV as text) times 100, else as is."""
    try:
        return 100.0 * float(value)
    except (TypeError, ValueError):
        return value


def _status_text(rows: list[dict[str, Any]]) -> str:
    return ", ".join(sorted({r["status"] + (f" ({r['reason']})" if r["reason"] else "") for r in rows}))


def _model_free_note(controllers: list[str], settings: dict[int, Settings]) -> list[str]:
    """Why a controller without a nominal model (its kind says so) has the same rows with and
    without the model error (7): the note under the I_RSE table, or nothing."""
    free = [c for c in controllers if c in MODEL_FREE]
    uncertain = [s for s, st in settings.items() if any(st["uncertainty"].values())]
    if not free or not uncertain:
        return []

    def rest(st: Settings) -> dict[str, Any]:  # the settings but the scenario and its model error
        return {k: v for k, v in st.items() if k not in ("scenario", "uncertainty")}

    twins = [
        f"its scenario {b} rows equal its scenario {a} rows"
        for b in uncertain
        for a in settings
        if a not in uncertain and rest(settings[a]) == rest(settings[b])
    ]
    names = " and ".join(free)
    return [
        "",
        f"Note: {names} uses no nominal model M0, C0, G0 (its kind in control/kinds.py), so the model error (7) of "
        f"scenario {', '.join(map(str, uncertain))} (`uncertainty.*`) does not reach it"
        + (f"; {', '.join(twins)}, the same runs without that error." if twins else "."),
    ]


def compare_table(
    rows: list[dict[str, Any]],
    command: str,
    ideal: dict[int, dict[str, Any]] | None = None,
    settings: dict[int, Settings] | None = None,
) -> str:
    """Markdown: I_RSE per controller and scenario (the paper's Table 4), then diagnostics.

    With repeats, each entry is the mean ± standard deviation over the repeats. `ideal` (per
    scenario) adds the reference row of exact joint tracking, from the task and the
    environment alone; `settings` (per scenario) adds the note on controllers that use no model."""
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["controller"], r["scenario"]), []).append(r)
    if ideal:
        controllers.append(IDEAL)
        for scenario in scenarios:
            groups[(IDEAL, scenario)] = [dict(ideal[scenario], status="reference", reason="exact joint tracking")]
    repeats = max(len(g) for g in groups.values())
    note = f" Mean ± standard deviation over {repeats} repeats with seeded disturbance phases." if repeats > 1 else ""
    lines = [
        f"Command: `{command}`, {time.strftime('%Y-%m-%d')}. Metrics: docs/experiment.md, section Metrics; "
        f"force metrics after the transient, contact loss after the grace time.{note}",
        "Symbols: I_RSE the paper's index (68) of the joint and force errors; e_i = q_i - q_d,i of joint i; "
        "d the mismatched disturbance, d^ its estimate; k_e δ the wall's spring force (stiffness k_e, "
        "deflection δ); shares of ticks in %.",
        *(
            [
                f"The {IDEAL} row is exact joint tracking of the task in this environment (q = q_d, the "
                "environment model's force at q_d, the torque tau* it needs; `puma-contact feasibility`)."
            ]
            if ideal
            else []
        ),
        "",
        "## I_RSE (68) per controller and scenario (the paper's Table 4)",
        "",
        "| controller | " + " | ".join(f"scenario {s}" for s in scenarios) + " |",
        "|---|" + "---|" * len(scenarios),
    ]
    for c in controllers:
        lines.append(f"| {c} | " + " | ".join(_cell_text(groups[(c, s)], "i_rse", True) for s in scenarios) + " |")
    lines += _model_free_note(controllers, settings or {})
    lines += [
        "",
        "## Diagnostics",
        "",
        "| controller | scenario | status | " + " | ".join(h for _, h in DIAGNOSTICS) + " |",
        "|---|---|---|" + "---|" * len(DIAGNOSTICS),
    ]
    for (c, s), group in groups.items():
        values = [_cell_text(group, k) for k, _ in DIAGNOSTICS]
        lines.append(f"| {c} | {s} | {_status_text(group)} | " + " | ".join(values) + " |")
    return "\n".join(lines) + "\n"


def run_compare(
    controllers: list[str],
    scenarios: list[int],
    overrides: dict[str, Any],
    folder: Path,
    options: GridOptions,
    command: str,
    progress=None,
) -> tuple[list[dict[str, Any]], str, list[Path]]:
    folder.mkdir(parents=True, exist_ok=True)
    rows = _run_cells(compare_cells(controllers, scenarios, overrides, folder, options), folder, options, progress)
    work = []
    for scenario in scenarios:
        # The figures show one run per controller: the first repeat.
        recs: dict[str, Any] = {}
        for r in rows:
            if r["scenario"] == scenario and r["status"] not in NO_RESULT:
                recs.setdefault(r["controller"], folder / r["recording"])
        if recs and options.figures:  # no figure of a scenario whose every run was lost
            work.append((recs, scenario, folder, command, options.figure_format))
    # A scenario's figures per worker process (drawing is most of a short compare's time),
    # the ideal trackers in the same pool after them: with 3 scenarios on 2 workers they fill
    # the second worker's wait for the third scenario's figures. A signal in this phase stops
    # the command too, and the tables come last.
    scenario_settings = {s: settings_mod.resolve(overrides=dict(overrides, scenario=s)) for s in scenarios}
    ideal_work = [(ideal_tracker, st) for st in scenario_settings.values()]
    done = map_in_processes(_call, [(scenario_figures, *item) for item in work] + ideal_work, options.jobs)
    figures = [path for paths in done[: len(work)] for path in paths]
    ideal = dict(zip(scenarios, done[len(work) :], strict=True))
    check_stop()
    table = compare_table(rows, command, ideal, scenario_settings)
    write_atomic(folder / "table.csv", rows_to_csv(rows))
    write_atomic(folder / "table.md", table)
    return rows, table, figures


def _call(fn: Any, *args: Any) -> Any:
    """fn(*args): one pool for work of several functions."""
    return fn(*args)


def _run_cells(cells: list[Cell], folder: Path, options: GridOptions, progress) -> list[dict[str, Any]]:
    """Run a grid's cells with its options, its results.csv in `folder`."""
    return run_grid(
        cells,
        options.jobs,
        progress,
        backend=options.backend,
        scheduler=options.scheduler,
        results=folder / RESULTS_CSV,
        resume=options.resume,
    )


def sweep_cells(
    param: str, values: list[Any], controllers: list[str], overrides: dict[str, Any], folder: Path, options: GridOptions
) -> list[Cell]:
    cells = []
    for value in values:
        for controller in controllers:
            o = dict(overrides, controller=controller)
            o[param] = value
            label = {"controller": controller, "param": param, "value": value}
            cells += _repeated(label, o, f"{controller}_{param.replace('.', '_')}_{value}", folder, options)
    return cells


def run_sweep(
    param: str,
    values: list[Any],
    controllers: list[str],
    overrides: dict[str, Any],
    folder: Path,
    options: GridOptions,
    progress=None,
    command: str | None = None,
) -> tuple[list[dict[str, Any]], list[Path]]:
    folder.mkdir(parents=True, exist_ok=True)
    rows = _run_cells(sweep_cells(param, values, controllers, overrides, folder, options), folder, options, progress)
    name = param.replace(".", "_")
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    check_stop()  # a signal in this phase stops the command too; the table comes last
    base = settings_mod.resolve(overrides=overrides)
    # The feasibility envelope of the sweep's task (section 12): where exact tracking stops.
    d_max = d_max_for(base) if param == "d_scale" else None
    figures = (
        sweep_figures(rows, param, SWEEP_METRICS, folder, base, command, options.figure_format, d_max=d_max)
        if numeric and options.figures
        else []
    )
    check_stop()
    write_atomic(folder / f"sweep_{name}.csv", rows_to_csv(rows))
    return rows, figures


def sweep_table(rows: list[dict[str, Any]], param: str) -> str:
    header = ["controller", param] + [f"{m} [%]" if m in PERCENT else m for m in SWEEP_METRICS] + ["status"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["controller"], r["value"]), []).append(r)
    for (controller, value), group in groups.items():
        cells = [controller, fmt(value)] + [_cell_text(group, m) for m in SWEEP_METRICS] + [_status_text(group)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
