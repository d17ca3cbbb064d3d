"""Human-readable summaries of a run: where it came from, its metrics, and a verdict."""

from __future__ import annotations

import math
from typing import Any

from puma_contact.experiment.loop import RunResult
from puma_contact.experiment.metrics import force_window_note
from puma_contact.settings import Settings

# Thresholds of the verdict: what counts as worth naming.
SATURATION_NOTABLE = 0.05  # share of ticks with a joint's commanded torque beyond its limit
SATURATION_DOMINANT = 0.5  # above this the torque limits, not the controller, decide the run
OBSERVER_NOTABLE = 1.0  # rad/s RMS |d - d^|: the estimate is useless for compensation
LIMIT_NOTABLE = 0.05  # share of ticks with a joint at the end of its range
SYMBOLS = "docs/experiment.md, section Metrics"  # where every symbol and metric of the summary is defined


def _fmt(x: float, unit: str = "", digits: int = 3) -> str:
    return "n/a" if math.isnan(x) else f"{x:.{digits}f}{unit}"


def _value(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def provenance(settings: Settings, overrides: dict[str, Any] | None = None) -> str:
    """Scenario, controller, preset, config file and the --set overrides, in one line."""
    s = settings
    parts = [
        f"scenario {s['scenario']}",
        f"controller {s['controller']}",
        f"preset {s['preset']}",
        f"task {s['task']} ({s['hybrid']})",
        f"d_scale {s['d_scale']:g}",
        f"tau_d_scale {s['tau_d_scale']:g}",
    ]
    if s.get("config"):
        parts.append(f"config {s['config']}")
    shown = {k: v for k, v in (overrides or {}).items() if k not in ("scenario", "controller", "config")}
    if shown:
        parts.append("overrides " + " ".join(f"{k}={_value(v)}" for k, v in shown.items()))
    return ", ".join(parts)


def _not_assessed(s: Settings) -> str:
    return f"the run ended within the grace time of {s['metrics']['contact_grace']:g} s"


def without_disturbance(settings: Settings, overrides: dict[str, Any] | None = None) -> str:
    """The command of the run the user made (config, scenario, controller, overrides) without
    the mismatched disturbance; ARHFPC's also with its preset re-tuned for contact."""
    s = settings
    parts = ["puma-contact run"] + ([f"--config {s['config']}"] if s.get("config") else [])
    parts += [f"--scenario {s['scenario']}", f"--controller {s['controller']}"]
    kept = (overrides or {}).items()
    parts += [f"--set {k}={_value(v)}" for k, v in kept if k not in ("scenario", "controller", "config", "d_scale")]
    parts.append("--set d_scale=0")
    if s["controller"] == "arhfpc" and "preset" not in (overrides or {}):  # the presets are ARHFPC's gains
        parts.append("--set preset=contact")
    return " ".join(parts)


def verdict(result: RunResult, overrides: dict[str, Any] | None = None) -> list[str]:
    """What the run's own diagnostics say went wrong (or that nothing did), most serious first."""
    s, m = result.settings, result.metrics
    causes: list[str] = []
    if result.status == "fault":
        causes.append(f"the run ended in a fault: {result.reason}")
    elif result.status != "completed":
        causes.append(f"the run was stopped ({result.reason}); the metrics cover the part that ran")
    shares = [m.get(f"saturation_share{i}", math.nan) for i in (1, 2, 3)]
    # The most saturated joint; among equals, the one asked for most beyond its limit.
    worst = max(range(3), key=lambda j: (shares[j], m[f"max_tau{j + 1}"] / s["torque_limit"][j]))
    if shares[worst] >= SATURATION_NOTABLE:
        limit = s["torque_limit"][worst]
        text = (
            f"joint {worst + 1} was saturated on {100 * shares[worst]:.0f} % of the ticks "
            f"(commanded up to {m[f'max_tau{worst + 1}']:.0f} N m against its {limit:g} N m limit)"
        )
        failed = m["contact_lost"] is True or result.status == "fault"
        if shares[worst] >= SATURATION_DOMINANT and failed:
            text += (
                "; the controller asks for more torque than the limits allow, so the limits decide the run: "
                "see whether the task fits within them with `puma-contact feasibility`"
            )
        causes.append(text)
    if m["contact_lost"] is True:
        run_after_grace = max(result.sim_time - s["metrics"]["contact_grace"], 0.0)
        causes.append(
            f"contact was lost for {m['contact_lost_time']:.1f} s of the {run_after_grace:.1f} s after the grace time"
        )
    if m["limit_share"] >= LIMIT_NOTABLE:
        causes.append(f"a joint rested at the end of its range on {100 * m['limit_share']:.0f} % of the ticks")
    if not math.isnan(m["observer_rms"]) and m["observer_rms"] >= OBSERVER_NOTABLE:
        causes.append(
            f"the disturbance observer is off by {m['observer_rms']:.1f} rad/s RMS "
            "(it takes saturation and joint-stop forces for d)"
        )
    if result.status == "completed" and m["contact_lost"] is False:
        held = (
            "contact held" if m["tension_time"] == 0 else f"the two-sided spring pulled for {m['tension_time']:.1f} s"
        )
        causes.insert(0, f"{held}; force RMS error {_fmt(m['force_rms'], ' N', 2)} after the transient")
    elif result.status == "completed" and m["contact_lost"] is not True:
        causes.insert(0, f"contact not assessed: {_not_assessed(s)}")
    lines = ["verdict: " + causes[0]] + [f"  also: {c}" for c in causes[1:]]
    if m["contact_lost"] is True and s["d_scale"] > 0:
        preset = " and ARHFPC's contact preset" if "preset=contact" in without_disturbance(s, overrides) else ""
        lines.append(f"  the same run without the mismatched disturbance{preset}: {without_disturbance(s, overrides)}")
    return lines


def run_summary(result: RunResult, overrides: dict[str, Any] | None = None) -> str:
    s, m = result.settings, result.metrics
    mt = s["metrics"]
    speed = result.sim_time / result.wall_time if result.wall_time > 0 else math.inf
    if m["contact_lost"] is not True and m["contact_lost"] is not False:
        contact = f"not assessed ({_not_assessed(s)})"
    elif s["wall"]["model"] == "spring" and not s["wall"]["one_sided"]:
        contact = (
            f"a two-sided spring (never left); it pulls for {m['tension_time']:.3f} s after {mt['contact_grace']:.1f} s"
        )
    elif m["contact_lost"]:
        contact = f"lost for {m['contact_lost_time']:.3f} s after {mt['contact_grace']:.1f} s"
    else:
        contact = f"held (after {mt['contact_grace']:.1f} s)"
    settled = (
        f"settled to +-{mt['settle_band']:g} N at {m['settling_time']:.2f} s"
        if not math.isnan(m["settling_time"])
        else f"not settled to +-{mt['settle_band']:g} N"
    )
    lines = [
        f"run: {provenance(s, overrides)}",
        f"status: {result.status}" + (f" ({result.reason})" if result.reason else ""),
        f"simulated {result.sim_time:.3f} s in {result.wall_time:.2f} s wall ({speed:.1f}x real time)",
        f"contact: {contact}",
        f"force after {mt['transient']:g} s: RMS error {_fmt(m['force_rms'], ' N', 2)}, "
        f"max |error| {_fmt(m['force_max'], ' N', 2)}; {settled}",
        "joint error RMS: "
        + " ".join(_fmt(m[f"rms_e{i}"], "", 4) for i in (1, 2, 3))
        + " rad (q - q_d of joints 1 2 3)",
        f"I_RSE (68): {_fmt(m['i_rse'])} (the paper's index of the joint and force errors)",
        f"saturation: {100 * m['saturation_share']:.1f} % of ticks; max |tau_cmd| "
        + " ".join(f"{m[f'max_tau{i}']:.1f}" for i in (1, 2, 3))
        + " N m (tau_cmd: the commanded torque, before the limits)",
        f"joint stops: {100 * m['limit_share']:.1f} % of ticks with a joint at the end of its range",
        f"observer RMS |d - d^|: {_fmt(m['observer_rms'], ' rad/s')} (d: the mismatched disturbance, d^: its estimate)",
        "force sensor against the wall's spring force k_e * deflection (k_e: the wall's stiffness): "
        f"RMS {_fmt(m['sensor_model_rms'], ' N', 3)} "
        f"(the plate's inertia while pressed: RMS {_fmt(m['plate_inertia_rms'], ' N', 3)})",
        f"symbols and metrics: {SYMBOLS}",
    ]
    lines += [note for note in (force_window_note(s),) if note]
    lines += [f"warning: {w}" for w in result.warnings]
    lines += verdict(result, overrides)
    return "\n".join(lines)
