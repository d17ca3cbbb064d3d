"""The feasibility envelope (EXPERIMENT.md section 12) against an independent computation.

tau* comes from MuJoCo's inverse dynamics; the reference here is tests/dh_reference.py, a
numpy standard-DH Newton-Euler written from the DH table (fed with the MJCF's two documented
inertia fixes and the armature on the diagonal), with d(t), d'(t), tau_d(t) and F_f written
out again from the paper's (65), (66) and (2), and the wall force mapped by the reference's
own TCP Jacobian.
"""

from __future__ import annotations

import json

import dh_reference as ref
import numpy as np
import pytest
from conftest import cli

from puma_contact.grid.feasibility import (
    D_SCALE_BOUND,
    analyse,
    d_max_for,
    mismatched_rate,
    report,
    search_d_max,
    torque_terms,
)
from puma_contact.plant import disturbances
from puma_contact.settings import resolve
from puma_contact.tasks.tasks import make_task

FIXED_INERTIA = ref.INERTIA_DIAG.copy()
FIXED_INERTIA[0] = [0.175, 0.35, 0.175]
FIXED_INERTIA[2, 2] = 0.020
FIXED_MASS = ref.MASS.copy()
FIXED_MASS[0] = 1e-6
# Jm G^2 to the 6 decimals EXPERIMENT.md section 1 lists (the MJCF's values); unrounded they
# differ by up to 4e-7 kg m^2, which shows as ~1e-6 N m at these accelerations.
ARMATURE = np.round(ref.ARMATURE, 6)
TOLERANCE = 1e-9  # N m; the measured worst error is printed by the test (about 1e-13)


def d_paper(t: float) -> np.ndarray:  # (65)
    return np.array(
        [
            np.cos(2.5 * t) - 2 * np.cos(3.5 * t),
            2 * np.cos(3.5 * t) - np.sin(2.5 * t),
            np.sin(2.5 * t) + 2 * np.cos(3.5 * t),
        ]
    )


def d_rate_paper(t: float, h: float = 1e-20) -> np.ndarray:  # d' by the complex step, exact to rounding
    return d_paper(t + 1j * h).imag / h


def friction_paper(v: np.ndarray) -> np.ndarray:  # (2) with phi1 = 0.2, g1 = 1, phi2 = phi3 = 0.5, g2 = g3 = 0.5
    return 0.2 * (np.tanh(v) - np.tanh(0.5 * v)) + 0.5 * np.tanh(0.5 * v) + 0.5 * v


def reference_tau(s: dict, q, qd, qdd, t: float, scale: float) -> np.ndarray:
    """tau* from the DH reference at one instant."""
    shift_d, shift_tau = disturbances.time_offsets(s["disturbance_seed"])
    rate = qd - scale * d_paper(t + shift_d)
    acc = qdd - scale * d_rate_paper(t + shift_d)
    armature = ARMATURE if s["robot"]["motor_inertia"] else np.zeros(6)
    rigid = ref.rnea(q, rate, acc, mass=FIXED_MASS, inertia_diag=FIXED_INERTIA, armature=armature)[:3]
    a = s["tau_d_amplitude"] * s["tau_d_scale"]
    tt = t + shift_tau
    tau_d = a * np.array([np.cos(4.5 * tt), np.sin(3.5 * tt), np.sin(4.5 * tt)])
    wall = s["wall"]
    normal = -1.0 if wall["side"] == "above" else 1.0
    if s["task"] == "plate_sweep":
        push = s["lambda_d"]
    else:  # the environment model at q_d, from the reference's own TCP
        push = wall["k_e"] * (ref.tcp(q)[2] - wall["x_e"]) * -normal
        if wall["model"] == "plate" or wall["one_sided"]:
            push = max(push, 0.0)
    f_wall = np.array([0.0, 0.0, normal * push])
    return rigid + tau_d + friction_paper(rate) - ref.tcp_jacobian(q).T @ f_wall


# A table pressed with 80 N: the wall's push lifts the arm, so joint 2's torque runs into
# -limit before +limit (its binding torque is negative).
PRESSED_HARD = {"wall.side": "below", "lambda_d": 80.0}
CASES = {
    "plate above, seeded": dict(disturbance_seed=3, tau_d_scale=0.7),
    "plate below": {"wall.side": "below"},
    "paper_sim (spring two-sided, no motor inertia)": dict(config="paper_sim"),
    "paper_joint, one-sided spring": {"task": "paper_joint", "wall.model": "spring", "wall.one_sided": True},
    "paper_joint, plate, scenario 2": {"task": "paper_joint", "scenario": 2},
    "plate below, pressed hard": PRESSED_HARD,
}


@pytest.mark.parametrize("overrides", CASES.values(), ids=CASES.keys())
def test_tau_star_matches_the_dh_reference(overrides):
    s = resolve(overrides=dict(overrides, duration=4.0))
    terms = torque_terms(s)
    task = make_task(s)
    worst, pulled = 0.0, False
    for scale in (0.0, 0.6, 1.3):
        tau = terms.tau(scale)
        for k in np.linspace(0, len(terms.t) - 1, 25).astype(int):
            t = float(terms.t[k])
            r = task.reference(t)
            want = reference_tau(s, r.q, r.qd, r.qdd, t, scale)
            worst = max(worst, float(np.abs(tau[k] - want).max()))
            pulled |= r.tcp[2] < s["wall"]["x_e"]
    print(f"worst |tau* - reference| = {worst:.2e} N m")
    assert worst < TOLERANCE
    if s["task"] == "paper_joint" and s["wall"]["model"] == "spring" and not s["wall"]["one_sided"]:
        assert pulled, "the two-sided spring case must sample the free side, where the spring pulls"


def test_d_rate_is_the_derivative_of_d():
    t = np.linspace(0.0, 30.0, 301)
    want = np.array([d_rate_paper(ti) for ti in t])
    np.testing.assert_allclose(mismatched_rate(t), want, atol=1e-12)


@pytest.fixture(scope="module")
def paper_terms():
    return torque_terms(resolve(overrides=dict(config="paper_sim", duration=12.0)))


def test_d_max_is_the_edge_of_the_feasible_scales(paper_terms):
    d_max = search_d_max(paper_terms)
    assert 0.0 < d_max < D_SCALE_BOUND
    assert paper_terms.margin(d_max).min() >= 0.0
    assert paper_terms.margin(d_max + 2e-3).min() < 0.0
    # To the bisection's 1e-3: the first infeasible scale on a 1e-4 grid lies within it.
    grid = np.arange(max(d_max - 0.02, 0.0), d_max + 0.02, 1e-4)
    first = next(float(x) for x in grid if not paper_terms.feasible(float(x)))
    assert d_max < first <= d_max + 1e-3 + 1e-4, (d_max, first)
    # Every scale below d_max is feasible, on a 1e-3 grid.
    assert all(paper_terms.feasible(float(x)) for x in np.arange(0.0, d_max, 1e-3))


def test_margin_is_limit_minus_abs_tau_also_where_the_binding_torque_is_negative():
    """limit - |tau*| from the DH reference, at the tick that binds just past d_max, where
    joint 2 needs more than its limit in the negative direction only."""
    s = resolve(overrides=dict(PRESSED_HARD, duration=2.0))
    terms = torque_terms(s)
    past = search_d_max(terms) + 2e-3
    tau, margin = terms.tau(past), terms.margin(past)
    k, joint = np.unravel_index(margin.argmin(), margin.shape)
    assert joint == 1 and tau[k, joint] < -terms.limit[joint] < 0.0
    assert (tau <= terms.limit).all()  # no positive torque is over its limit here
    task = make_task(s)
    for i in sorted({0, int(k), len(terms.t) // 2, len(terms.t) - 1}):
        t = float(terms.t[i])
        r = task.reference(t)
        want = terms.limit - np.abs(reference_tau(s, r.q, r.qd, r.qdd, t, past))
        np.testing.assert_allclose(margin[i], want, rtol=0, atol=TOLERANCE)
    assert margin[k, joint] < 0.0 and not terms.feasible(past)


def test_d_max_at_the_ends_of_the_search():
    short = dict(config="paper_sim", duration=2.0)
    weak = analyse(resolve(overrides=dict(short, torque_limit=[1.0, 1.0, 1.0])))
    assert weak["d_max"] == 0.0 and weak["infeasible_at_zero"] and not weak["d_max_at_bound"]
    assert "d_max = 0: infeasible even at d_scale 0" in report(weak)
    strong = analyse(resolve(overrides=dict(short, torque_limit=[1e4, 1e4, 1e4])))
    assert strong["d_max"] == D_SCALE_BOUND and strong["d_max_at_bound"] and not strong["infeasible_at_zero"]
    assert f"d_max >= {D_SCALE_BOUND:g}: feasible up to the search bound" in report(strong)


def test_feasibility_command_writes_json_and_figure(tmp_path):
    proc = cli("feasibility", "--config", "paper_sim", "--duration", "3", "--out", "f", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((tmp_path / "f" / "feasibility.json").read_text())
    assert len(data["worst_margin"]) == 3 and len(data["worst_time"]) == 3
    s = resolve(overrides=dict(config="paper_sim", duration=3.0))
    assert data["d_max"] == d_max_for(s)
    terms = torque_terms(s)
    margin = terms.margin(1.0)
    np.testing.assert_allclose(data["worst_margin"], margin.min(axis=0), atol=1e-12)
    np.testing.assert_allclose(data["worst_time"], terms.t[margin.argmin(axis=0)])
    assert f"d_max = {data['d_max']:.3f}" in proc.stdout
    assert "necessary for exact tracking" in proc.stdout
    assert (tmp_path / "f" / "feasibility.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--set", "wall.side=left"], "wall.side"),
        (["--config", "no_such_config"], "no_such_config"),
        (["--duration", "-1"], "duration"),
    ],
)
def test_feasibility_bad_input_exits_2_with_one_line(tmp_path, args, needle):
    proc = cli("feasibility", *args, "--out", "f", cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], proc.stderr
    assert not (tmp_path / "f").exists()


def test_a_cartesian_path_outside_the_wall_is_flagged():
    pressed = analyse(resolve(overrides=dict(duration=1.0)))
    assert pressed["path_off_the_wall"] == 0.0
    # lambda_d = 0 puts the desired TCP on the undeflected face: nothing is pressed.
    touching = analyse(resolve(overrides=dict(duration=1.0, lambda_d=0.0)))
    assert touching["path_off_the_wall"] == pytest.approx(1.001)


def test_d_scale_sweep_figures_draw_d_max(tmp_path):
    """The sweep's figures mark d_max of the sweep's own settings (here the table, d_max ~1)."""
    out = tmp_path / "sweep"
    done = cli(
        "sweep", "--param", "d_scale", "--values", "0,1", "--controllers", "pd", "--duration", "0.3",
        "--config", "table", "--figure-format", "svg", "--jobs", "1", "--out", str(out), cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    from puma_contact.grid.feasibility import d_max_for
    from puma_contact.settings import resolve

    d_max = d_max_for(resolve(overrides={"config": "table", "duration": 0.3}))
    figure = (out / "i_rse_vs_d_scale.svg").read_text()
    assert f"d_max = {d_max:.3g}" in figure
