"""Human-readable summaries of a run's metrics."""

from __future__ import annotations

import math

from puma_contact.loop import RunResult
from puma_contact.metrics import force_window_note


def _fmt(x: float, unit: str = "", digits: int = 3) -> str:
    return "n/a" if math.isnan(x) else f"{x:.{digits}f}{unit}"


def run_summary(result: RunResult) -> str:
    s, m = result.settings, result.metrics
    mt = s["metrics"]
    speed = result.sim_time / result.wall_time if result.wall_time > 0 else math.inf
    contact = (
        f"lost for {m['contact_lost_time']:.3f} s after {mt['contact_grace']:.1f} s"
        if m["contact_lost"] else f"held (after {mt['contact_grace']:.1f} s)"
    )
    settled = (
        f"settled to +-{mt['settle_band']:g} N at {m['settling_time']:.2f} s"
        if not math.isnan(m["settling_time"]) else f"not settled to +-{mt['settle_band']:g} N"
    )
    lines = [
        f"run: scenario {s['scenario']}, controller {s['controller']}, task {s['task']} ({s['hybrid']}), "
        f"d_scale {s['d_scale']:g}, tau_d_scale {s['tau_d_scale']:g}",
        f"status: {result.status}" + (f" ({result.reason})" if result.reason else ""),
        f"simulated {result.sim_time:.3f} s in {result.wall_time:.2f} s wall ({speed:.1f}x real time)",
        f"contact: {contact}",
        f"force after {mt['transient']:g} s: RMS error {_fmt(m['force_rms'], ' N', 2)}, "
        f"max |error| {_fmt(m['force_max'], ' N', 2)}; {settled}",
        "joint error RMS: " + " ".join(_fmt(m[f"rms_e{i}"], "", 4) for i in (1, 2, 3)) + " rad",
        f"I_RSE (68): {_fmt(m['i_rse'])}",
        f"saturation: {100 * m['saturation_share']:.1f} % of ticks; max |tau_cmd| "
        + " ".join(f"{m[f'max_tau{i}']:.1f}" for i in (1, 2, 3)) + " N m",
        f"joint stops: {100 * m['limit_share']:.1f} % of ticks with a joint at the end of its range",
        f"observer RMS |d - d^|: {_fmt(m['observer_rms'], ' rad/s')}",
    ]
    lines += [note for note in (force_window_note(s),) if note]
    lines += [f"warning: {w}" for w in result.warnings]
    return "\n".join(lines)
