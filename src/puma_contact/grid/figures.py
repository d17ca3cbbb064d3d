"""Figures of a compare grid (the paper's Figures 2-18) and of a sweep, drawn from the recordings.

Every controller has one colour in every figure. A compare figure has a panel per controller
(and per joint), so that 30 s of chattering signals stay readable: where a panel holds more
samples than it has room for, it draws the band between the minimum and maximum of each
time bin and the bin's mean as a line. Torque panels show the limits, a run that ended in a
fault is marked where it ended, and each figure carries its provenance in a footer. The
layout is matplotlib's constrained one: legends sit outside the data, and the footer, wrapped
to the canvas's width, below everything else.
"""

from __future__ import annotations

import hashlib
import math
import os
import textwrap
from pathlib import Path
from typing import Any, cast

import matplotlib

if not os.environ.get("MPLBACKEND"):  # one the user chose stays: Jupyter sets its inline one
    matplotlib.use("Agg")
matplotlib.rcParams["svg.fonttype"] = "none"  # SVG text stays text: editable, searchable
matplotlib.rcParams["pdf.fonttype"] = 42  # TrueType in PDF, as journals ask
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.layout_engine import ConstrainedLayoutEngine
from matplotlib.patches import Patch

from puma_contact.grid.backends import NO_RESULT
from puma_contact.recording.readback import read_recording

DPI = 110  # the figures are drawn at the resolution they are saved at: text extents depend on it
BINS = 600  # time bins per panel: above this many samples a panel draws min-max band + mean
JOINTS = (1, 2, 3)
COLORS = {"arhfpc": "#1f77b4", "pd": "#ff7f0e", "smc": "#2ca02c", "backstepping": "#d62728"}
PLUGIN_COLORS = ("#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")
FAULT_COLOR = "#b00000"
FOOTER_SIZE = 7  # pt
MARGIN = 4.0  # px between the canvas's edge and the footer
BAND = "band: min-max of each time bin, line: its mean"  # the legend entry of _trace's bands
# The paper's figure of each compare figure, per scenario (Figures 3-17); Figures 2 and 18
# are the paper's only ones of d^ and of W, named in every scenario.
PAPER_FIGURES: dict[str, dict[int, int] | int] = {
    "tracking": {1: 3, 2: 8, 3: 13},
    "joint_errors": {1: 4, 2: 9, 3: 14},
    "control_effort": {1: 5, 2: 10, 3: 15},
    "force": {1: 6, 2: 11, 3: 16},
    "force_error": {1: 7, 2: 12, 3: 17},
    "d_estimate": 2,
    "rbf_weights": 18,
}
SWEEP_LABELS = {
    "i_rse": r"$I_{RSE}$ (68) [rad and N, mixed]",
    "force_rms": r"RMS force error $\lambda - \lambda_d$ after the transient [N]",
    "force_max": r"largest $|\lambda - \lambda_d|$ after the transient [N]",
    "saturation_share": "ticks in saturation [%]",
    "contact_lost_time": "time without contact [s]",
    "rms_e1": r"RMS position error $q_1 - q_{d,1}$ [rad]",
    "rms_e2": r"RMS position error $q_2 - q_{d,2}$ [rad]",
    "rms_e3": r"RMS position error $q_3 - q_{d,3}$ [rad]",
}
# Titles stay plain text (mathtext would split an SVG's title into glyphs); the labels carry the symbols.
SWEEP_TITLES = {"i_rse": "I_RSE (68)", "force_rms": "Force RMS error", "force_max": "Largest force error"}
PERCENT = {"saturation_share"}  # shares (0-1) in the results, drawn in %
PARAM_LABELS = {
    "d_scale": r"scale of the mismatched disturbance $d$ (d_scale)",
    "tau_d_scale": r"scale of the matched disturbance $\tau_d$ (tau_d_scale)",
    "wall.k_e": r"wall stiffness $k_e$ [N/m]",
    "lambda_d": r"desired force $\lambda_d$ [N]",
    "duration": "duration [s]",
}


def controller_color(name: str) -> str:
    """The colour of a controller in every figure (a plugin's is fixed by its name)."""
    if name in COLORS:
        return COLORS[name]
    return PLUGIN_COLORS[int(hashlib.sha1(name.encode()).hexdigest(), 16) % len(PLUGIN_COLORS)]


def provenance_footer(settings: dict[str, Any], command: str | None = None, swept: str | None = None) -> str:
    """What produced a figure: scenario, preset, disturbance scales, config, duration, command.
    A sweep's `swept` parameter is named as swept, not with the value of its base settings."""
    parts = {
        "scenario": f"scenario {settings['scenario']}",
        "preset": f"preset {settings['preset']}",
        "d_scale": f"d_scale {settings['d_scale']:g}",
        "tau_d_scale": f"tau_d_scale {settings['tau_d_scale']:g}",
        "task": f"task {settings['task']}",
        "duration": f"{settings['duration']:g} s",
    }
    if settings.get("config"):
        parts = {"config": f"config {settings['config']}", **parts}
    if swept is not None:
        parts.pop(swept, None)
        parts["swept"] = f"swept: {swept}"
    text = ", ".join(parts.values())
    return text + (f"\n{command}" if command else "")


def new_figure(nrows: int, ncols: int, size: tuple[float, float], **kwargs: Any) -> tuple[plt.Figure, np.ndarray]:
    return plt.subplots(nrows, ncols, figsize=size, dpi=DPI, layout="constrained", squeeze=False, **kwargs)


def _renderer(fig: plt.Figure) -> Any:
    """The Agg canvas's renderer (the backend chosen above), to measure text before saving."""
    return cast(Any, fig.canvas).get_renderer()


def legend_below(fig: plt.Figure, axes: np.ndarray) -> None:
    """One legend for the figure, below the panels (`_footer` places it): every label of its
    axes once, in as many columns as the canvas's width holds."""
    entries: dict[str, Any] = {}
    for ax in axes.flat:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(label, handle)
    if BAND in entries:  # one entry for every controller's band, in no controller's colour
        entries[BAND] = Patch(color="0.5", alpha=0.35, lw=0)
        entries[BAND] = entries.pop(BAND)  # last
    renderer = _renderer(fig)
    for ncol in range(min(len(entries), 4), 0, -1):
        legend = fig.legend(entries.values(), entries.keys(), loc="lower center", ncol=ncol, fontsize=8)
        if ncol == 1 or legend.get_window_extent(renderer).width <= fig.bbox.width - 2 * MARGIN:
            return
        legend.remove()


def _footer(fig: plt.Figure, text: str) -> None:
    """The provenance at the foot of the canvas, wrapped to its width, and the figure's legend
    above it; the layout keeps the panels above both."""
    renderer = _renderer(fig)
    note = fig.text(
        MARGIN / fig.bbox.width,
        MARGIN / fig.bbox.height,
        text,
        fontsize=FOOTER_SIZE,
        color="#555555",
        va="bottom",
        ha="left",
        parse_math=False,  # a command line is not mathtext
    )
    width = fig.bbox.width - 2 * MARGIN
    lines = text.split("\n")
    while note.get_window_extent(renderer).width > width:
        chars = int(0.9 * max(len(line) for line in lines))
        lines = [part for line in lines for part in textwrap.wrap(line, chars, break_on_hyphens=False)]
        note.set_text("\n".join(lines))
    bottom = note.get_window_extent(renderer).height + 2 * MARGIN  # px
    for legend in fig.legends:
        legend.set_bbox_to_anchor((0.5, bottom / fig.bbox.height), transform=fig.transFigure)
        bottom += legend.get_window_extent(renderer).height + MARGIN
    engine = fig.get_layout_engine()
    assert isinstance(engine, ConstrainedLayoutEngine)  # new_figure's
    engine.set(rect=(0, bottom / fig.bbox.height, 1, 1 - bottom / fig.bbox.height))


def save_figure(fig: plt.Figure, path: Path, footer: str) -> None:
    _footer(fig, footer)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    fig.savefig(tmp)  # at the figure's own DPI, as it was laid out
    plt.close(fig)
    os.replace(tmp, path)


def _trace(ax: plt.Axes, t: np.ndarray, y: np.ndarray, color: str, label: str | None = None, style: str = "-") -> None:
    """A line, or for long signals the min-max band and mean of each time bin."""
    if len(t) <= 2 * BINS:
        ax.plot(t, y, style, color=color, lw=0.9, label=label)
        return
    edges = np.linspace(0, len(t), BINS + 1).astype(int)
    starts = edges[:-1]
    tb = t[starts + np.diff(edges) // 2]
    low, high = np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts)
    ax.fill_between(tb, low, high, color=color, alpha=0.25, lw=0, label=BAND)
    ax.plot(tb, np.add.reduceat(y, starts) / np.diff(edges), style, color=color, lw=0.9, label=label)


def _mark_end(ax: plt.Axes, run: dict) -> None:
    if run["fault"] is not None:
        ax.axvline(run["fault"], color=FAULT_COLOR, lw=1.0, ls=":")
        late = run["fault"] > 0.5 * float(run["settings"]["duration"])  # the label on the side with room
        ax.text(
            run["fault"],
            0.98,
            f"fault at {run['fault']:.2f} s " if late else f" fault at {run['fault']:.2f} s",
            transform=ax.get_xaxis_transform(),
            color=FAULT_COLOR,
            fontsize=7,
            va="top",
            ha="right" if late else "left",
        )


def _title(kind: str, scenario: int, text: str) -> str:
    paper = PAPER_FIGURES.get(kind)
    number = paper.get(scenario) if isinstance(paper, dict) else paper
    return f"{text}, scenario {scenario}" + (f" (the paper's Fig. {number})" if number else "")


def _joint_grid(
    runs: dict[str, dict],
    kind: str,
    scenario: int,
    title: str,
    ylabel: str,
    values,
    reference=None,
    limits=None,
    reference_label: str = "desired",
) -> plt.Figure:
    """Rows: joints 1-3; columns: controllers."""
    names = list(runs)
    fig, axes = new_figure(3, len(names), (max(3.4 * len(names) + 1.0, 7.5), 7.5), sharex=True, sharey="row")
    for c, name in enumerate(names):
        a = runs[name]
        y = values(a)
        for j in range(3):
            ax = axes[j, c]
            _trace(ax, a["t"], y[:, j], controller_color(name), label=name)
            if reference is not None:
                ax.plot(a["t"], reference(a)[:, j], "k--", lw=0.8, label=reference_label)
            if limits is not None:
                for sign in (1, -1):
                    ax.axhline(
                        sign * limits[j], color="#444444", lw=0.8, ls="--", label="torque limit" if sign == 1 else None
                    )
            _mark_end(ax, a)
            ax.grid(alpha=0.3)
            if c == 0:
                ax.set_ylabel(f"joint {JOINTS[j]}: {ylabel}")
        axes[0, c].set_title(name, color=controller_color(name))
        axes[-1, c].set_xlabel("time [s]")
    legend_below(fig, axes)
    fig.suptitle(_title(kind, scenario, title))
    return fig


def _panels(
    runs: dict[str, dict], kind: str, scenario: int, title: str, ylabel: str, values, reference=None
) -> plt.Figure:
    """A panel per controller, stacked, sharing both axes."""
    names = list(runs)
    fig, axes = new_figure(len(names), 1, (8.0, 1.9 * len(names) + 1.4), sharex=True, sharey=True)
    for ax, name in zip(axes[:, 0], names, strict=False):
        a = runs[name]
        _trace(ax, a["t"], values(a), controller_color(name), label=name)
        if reference is not None:
            ax.plot(a["t"], reference(a), "k--", lw=0.8, label="desired")
        _mark_end(ax, a)
        ax.set_ylabel(ylabel)
        ax.set_title(name, color=controller_color(name), fontsize=9, loc="left")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    legend_below(fig, axes)
    fig.suptitle(_title(kind, scenario, title))
    return fig


def _load(path: Path) -> dict:
    rec = read_recording(path)
    run: dict[str, Any] = dict(rec.arrays())
    status = rec.status or {}
    run["fault"] = float(status["sim_time"]) if status.get("status") == "fault" else None
    run["settings"] = rec.settings
    return run


def scenario_figures(
    recordings: dict[str, Path], scenario: int, folder: Path, command: str | None = None, fmt: str = "png"
) -> list[Path]:
    """All figures of one scenario from {controller: recording}; returns the files written."""
    from puma_contact.settings import unflatten

    runs = {name: _load(path) for name, path in recordings.items()}
    if not runs:
        return []
    settings = unflatten(next(iter(runs.values()))["settings"])
    footer = provenance_footer(settings, command)
    limits = settings["torque_limit"]
    s = f"s{scenario}"
    figures = {
        "tracking": _joint_grid(
            runs,
            "tracking",
            scenario,
            "Joint positions",
            "$q$ [rad]",
            lambda a: a["q"],
            reference=lambda a: a["q_d"],
            reference_label="desired $q_d$",
        ),
        "joint_errors": _joint_grid(
            runs, "joint_errors", scenario, "Joint position errors", "$q - q_d$ [rad]", lambda a: a["q"] - a["q_d"]
        ),
        "control_effort": _joint_grid(
            runs,
            "control_effort",
            scenario,
            "Applied joint torque",
            r"$\tau$ [N m]",
            lambda a: a["tau"],
            limits=limits,
        ),
        "force": _panels(
            runs,
            "force",
            scenario,
            "Contact force",
            r"$\lambda$ [N]",
            lambda a: a["force"],
            reference=lambda a: a["force_d"],
        ),
        "force_error": _panels(
            runs,
            "force_error",
            scenario,
            "Contact force error",
            r"$\lambda - \lambda_d$ [N]",
            lambda a: a["force"] - a["force_d"],
        ),
    }
    observed = {k: v for k, v in runs.items() if "d_hat" in v}
    if observed:
        figures["d_estimate"] = _joint_grid(
            observed,
            "d_estimate",
            scenario,
            "Mismatched disturbance and its estimate",
            r"$\hat{d}$ and $d$ [rad/s]",
            lambda a: a["d_hat"],
            reference=lambda a: a["d"],
            reference_label="$d$ (plant truth)",
        )
    weighted = {k: v for k, v in runs.items() if "w_norm" in v}
    if weighted:
        figures["rbf_weights"] = _joint_grid(
            weighted,
            "rbf_weights",
            scenario,
            "RBF network weight norms",
            r"$\|W_i\|$ [-]",
            lambda a: a["w_norm"],
        )
    written = []
    for kind, fig in figures.items():
        path = folder / f"{kind}_{s}.{fmt}"
        save_figure(fig, path, footer)
        written.append(path)
    return written


def sweep_figures(
    rows: list[dict],
    param: str,
    metrics: tuple[str, ...],
    folder: Path,
    settings: dict[str, Any] | None = None,
    command: str | None = None,
    fmt: str = "png",
    d_max: float | None = None,
) -> list[Path]:
    """One figure per metric against the swept parameter, a line per controller. Runs that
    ended in a fault are drawn as crosses at the metrics of the part they ran; lost runs are
    counted in the footer. For a d_scale sweep, d_max (the feasibility envelope) is a
    vertical line: exact tracking is possible only to its left."""
    written = []
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    lost = sum(r["status"] in NO_RESULT for r in rows)
    footer = provenance_footer(settings, command, swept=param) if settings else (command or "")
    if lost:
        footer += f"\n{lost} of {len(rows)} runs lost or failed (no metrics)"
    for metric in metrics:
        scale = 100.0 if metric in PERCENT else 1.0
        fig, axes = new_figure(1, 1, (7.5, 4.6))
        ax = axes[0, 0]
        faulted = False
        for name in controllers:
            color = controller_color(name)
            by_value: dict[float, list[float]] = {}
            for r in rows:
                if r["controller"] == name and r["status"] == "completed":
                    by_value.setdefault(float(r["value"]), []).append(scale * float(r[metric]))
            x = sorted(by_value)
            mean = np.array([np.mean(by_value[v]) for v in x])
            ax.plot(x, mean, "o-", color=color, label=name)
            if any(len(by_value[v]) > 1 for v in x):  # repeats: show the spread
                std = np.array([np.std(by_value[v]) for v in x])
                ax.fill_between(x, mean - std, mean + std, color=color, alpha=0.2)
            faults = [
                (float(r["value"]), scale * float(r[metric]))
                for r in rows
                if r["controller"] == name and r["status"] == "fault"
            ]
            if faults:
                faulted = True
                fx, fy = zip(*faults, strict=False)
                ax.plot(fx, fy, "x", color=color, ms=9, mew=2)
        if faulted:
            ax.plot([], [], "x", color="black", ms=9, mew=2, label="ended in a fault (metrics of the part run)")
        if d_max is not None:
            ax.axvline(
                d_max,
                color="0.3",
                ls="--",
                lw=1.2,
                label=f"d_max = {d_max:.3g} (feasible: necessary, not sufficient)",
            )
        ax.set_xlabel(PARAM_LABELS.get(param, param))
        ax.set_ylabel(SWEEP_LABELS.get(metric, metric))
        ax.grid(alpha=0.3)
        legend_below(fig, axes)
        title = SWEEP_TITLES.get(metric, SWEEP_LABELS.get(metric, metric).split(" [")[0])
        ax.set_title(f"{title[0].upper()}{title[1:]} against {param}")
        path = folder / f"{metric}_vs_{param.replace('.', '_')}.{fmt}"
        save_figure(fig, path, footer)
        written.append(path)
    return written


def tune_figures(
    rows: list[dict[str, Any]],
    space: tuple,
    objective: str,
    folder: Path,
    settings: dict[str, Any],
    command: str | None = None,
) -> list[Path]:
    """A tune's optimisation history (every trial's objective and the best so far) and a
    slice per free gain (the objective against the gain's factor), failed trials marked."""
    footer = provenance_footer(settings, command)
    color = controller_color(settings["controller"])
    number = np.array([r["trial"] for r in rows])
    value = np.array([float(r["objective"]) if r["status"] == "completed" else np.nan for r in rows])
    ok = np.isfinite(value)
    failed = np.array([r["status"] not in ("completed", "interrupted") for r in rows])
    fig, axes = new_figure(1, 1, (8, 4.5))
    ax = axes[0, 0]
    ax.plot(number[ok], value[ok], "o", color=color, ms=4, label=f"{objective} of a trial")
    if ok.any():
        best = np.fmin.accumulate(np.where(ok, value, np.inf))
        shown = np.isfinite(best)
        ax.step(number[shown], best[shown], where="post", color="black", lw=1.2, label="best so far")
        ax.set_yscale("log")
        if failed.any():  # at the lowest value: a failed trial has none
            low = np.nanmin(value)
            ax.plot(number[failed], np.full(failed.sum(), low), "x", color=FAULT_COLOR, label="failed trial")
    ax.set_xlabel("trial")
    ax.set_ylabel(objective)
    ax.set_title(f"tune {settings['controller']}: {objective} per trial ({ok.sum()} of {len(rows)} completed)")
    ax.grid(alpha=0.3)
    legend_below(fig, axes)
    history = folder / "history.png"
    save_figure(fig, history, footer)
    free = [g for g in space if not g.fixed]
    if not free:
        return [history]
    cols = min(4, len(free))
    nrows = math.ceil(len(free) / cols)
    fig, axes = new_figure(nrows, cols, (3.2 * cols, 2.8 * nrows), sharey=True)
    for ax, gain in zip(axes.flat, free, strict=False):
        factor = np.array([float(r[f"{gain.key}_factor"]) for r in rows])
        ax.scatter(factor[ok], value[ok], c=number[ok], cmap="viridis", s=12)
        ax.set_xscale("log")
        ax.set_xlim(gain.low, gain.high)
        if ok.any():
            ax.set_yscale("log")
            ax.plot(factor[failed], np.full(failed.sum(), np.nanmin(value)), "x", color=FAULT_COLOR, ms=5)
        ax.set_xlabel(f"{gain.key} (x its value)", fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(free) :]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel(objective)
    title = f"tune {settings['controller']}: {objective} against each gain (colour: trial number; x: failed)"
    fig.suptitle(title, fontsize=10)
    gains = folder / "gains.png"
    save_figure(fig, gains, footer)
    return [history, gains]
