"""`puma-contact smoke`: every controller in every scenario and task, briefly, with checks.

The command users put in their own CI. Each run must end without a fault, keep a finite
state, never apply a torque beyond the limits, and leave a readable, complete recording
whose every tick is there.
"""

from __future__ import annotations

import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

from puma_contact.experiment.runner import run_recorded
from puma_contact.grid.backends import Cell, run_grid
from puma_contact.recording.readback import read_recording
from puma_contact.settings import CHOICES, resolve


def smoke_cells(duration: float, folder: Path, config: str = "", force: bool = False) -> list[Cell]:
    """Every task x scenario x controller; a config applies to all, beneath the cell's choices."""
    cells = []
    for task in CHOICES["task"]:
        for scenario in CHOICES["scenario"]:
            for controller in CHOICES["controller"]:
                label = {"controller": controller, "scenario": scenario, "task": task}
                overrides = {
                    "controller": controller,
                    "scenario": scenario,
                    "task": task,
                    "duration": duration,
                    "config": config,
                }
                cells.append(Cell(label, overrides, folder / f"{task}_s{scenario}_{controller}.mcap", force=force))
    return cells


def smoke_check(cell: Cell) -> dict[str, Any]:
    """Worker: run one cell, read its recording back and check the invariants."""
    start = time.perf_counter()
    s = resolve(overrides=cell.overrides)
    result = run_recorded(s, cell.path, force=cell.force)
    problems = []
    if result.status != "completed":
        problems.append(f"run ended {result.status}: {result.reason}")
    rec = read_recording(cell.path)
    expected = round(s["duration"] / s["control_period"])
    if not rec.complete or rec.status is None:
        problems.append("recording is not complete")
    if len(rec.rows) != expected:
        problems.append(f"recording has {len(rec.rows)} of {expected} ticks")
    if not np.isfinite(rec.rows).all():
        problems.append("non-finite values in the recording")
    a = rec.arrays()
    if len(rec.rows) and (np.abs(a["tau"]) > np.array(s["torque_limit"]) + 1e-12).any():
        problems.append("applied torque beyond the limits")
    row = dict(cell.label)
    row.update(ok=not problems, problems="; ".join(problems), seconds=time.perf_counter() - start)
    return row


def junit_xml(rows: list[dict[str, Any]]) -> str:
    failures = sum(not r["ok"] for r in rows)
    suite = ET.Element("testsuite", name="puma-contact smoke", tests=str(len(rows)), failures=str(failures))
    for r in rows:
        case = ET.SubElement(
            suite,
            "testcase",
            classname=f"smoke.{r['task']}",
            name=f"{r['controller']}-scenario{r['scenario']}",
            time=f"{r['seconds']:.3f}",
        )
        if not r["ok"]:
            ET.SubElement(case, "failure", message=r["problems"])
    return ET.tostring(suite, encoding="unicode", xml_declaration=True)


def run_smoke(duration: float, folder: Path, jobs: int, config: str = "", force: bool = False) -> list[dict[str, Any]]:
    rows = run_grid(smoke_cells(duration, folder, config, force), jobs, worker=smoke_check)
    for row in rows:
        if row.get("status") == "lost":  # its worker crashed: a failed check
            row.update(ok=False, problems=f"run lost: {row['reason']}", seconds=float("nan"))
    return rows
