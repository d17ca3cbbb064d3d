"""The claims table's references (tools/results.py, docs/results.md): the ideal tracker, the
ideal observer's floor, and the time in tension on a two-sided spring."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np

import puma_contact
from puma_contact.grid.feasibility import ideal_tracker
from puma_contact.settings import resolve


def results_tool():
    path = Path(__file__).resolve().parents[2] / "tools" / "results.py"
    spec = importlib.util.spec_from_file_location("results_tool", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_ideal_observer_passes_l_s_over_s_plus_l():
    """On d = sin(w t) the printed observer with a perfect model (D2) settles to the gain
    w / sqrt(w^2 + L^2) and the error 1 / |1 + j w / L|: with L = 1 at w = 3 rad/s, d - d^ is
    31.6 % of d, a floor no observer of this form gets under."""
    tool = results_tool()
    period, w = 0.001, 3.0
    t = np.arange(0.0, 20.0, period)
    d = np.sin(w * t)[:, None] * np.ones(3)
    estimate = tool.ideal_observer(d, np.zeros(3), np.ones(3), period)
    late = t >= t[-1] - 5 * 2.0 * math.pi / w  # five whole periods, after the start has decayed
    error = np.sqrt(np.mean((d - estimate)[late] ** 2)) / np.sqrt(np.mean(d[late] ** 2))
    assert math.isclose(error, 1.0 / math.sqrt(1.0 + w * w), rel_tol=2e-3)
    gain = np.sqrt(np.mean(estimate[late] ** 2)) / np.sqrt(np.mean(d[late] ** 2))
    assert math.isclose(gain, w / math.sqrt(1.0 + w * w), rel_tol=2e-3)


def test_the_ideal_tracker_in_the_papers_simulation_misses_the_force_by_the_kinematics():
    """Exact tracking of (64) on the two-sided spring: zero joint error, and the force is what
    the kinematics give, tens of N off lambda_d, with the spring pulling for seconds."""
    m = ideal_tracker(resolve(config="paper_sim", overrides={"duration": 8.0, "d_scale": 0.0}))
    assert m["rms_e1"] == m["rms_e2"] == m["rms_e3"] == 0.0
    assert m["force_rms"] > 20.0
    assert m["tension_time"] > 1.0
    assert m["contact_lost"] is False  # a two-sided spring is never left


def test_the_ideal_tracker_on_the_plate_meets_the_force_exactly():
    """plate_sweep's desired TCP height is x_e + lambda_d / k_e, so exact tracking gives lambda_d."""
    m = ideal_tracker(resolve(overrides={"duration": 3.0, "d_scale": 0.0}))
    assert m["force_rms"] < 1e-9 and m["i_rse"] < 1e-9
    assert not m["contact_lost"]


def test_a_two_sided_spring_reports_time_in_tension_not_contact_loss():
    pulled = puma_contact.run({"wall.model": "spring"}, controller="pd", duration=3.0, d_scale=1.0)
    clamped = puma_contact.run(
        {"wall.model": "spring", "wall.one_sided": True}, controller="pd", duration=3.0, d_scale=1.0
    )
    a = pulled.arrays()
    after = a["t"] >= pulled.settings["metrics"]["contact_grace"] - 5e-4
    assert pulled.metrics["contact_lost"] is False
    assert math.isclose(pulled.metrics["tension_time"], float(np.sum(a["force"][after] < 0.0)) * 0.001)
    assert pulled.metrics["tension_time"] > 0.0  # not vacuous: PD's spring pulls at d_scale 1
    assert clamped.metrics["tension_time"] == 0.0
