"""The feasibility envelope (EXPERIMENT.md section 12): can any controller do the task at all?

The torque an ideal controller with perfect knowledge needs so that the links follow the
desired path exactly while the wall pushes back with lambda_d. The slip adds d to the link
rate, so the joints must move with q' = q_d' - s d(t), q'' = q_d'' - s d'(t) (s = d_scale):

    tau*(t) = M(q_d) q'' + C(q_d, q') q' + G(q_d) + tau_d(t) + F_f(q') - J(q_d)^T f_wall

M, C and G come from MuJoCo's inverse dynamics on the robot model (armature as set by
`robot.motor_inertia`, no joint stops: the stops are not part of the rigid-body torque).
C(q, x) x is quadratic in x, so with a = q_d', b = d the velocity term splits exactly into
h(a) - s [h(a + b) - h(a - b)] / 2 + s^2 h(b); the inverse dynamics is evaluated once per
tick and every scale s after that costs a few array operations over the whole time grid.

Feasibility is necessary for exact tracking. It is not a bound on what a controller does
once the limits are violated.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from puma_contact.plant import disturbances
from puma_contact.robot.model import N_JOINTS, load_robot_model
from puma_contact.settings import Settings, WallSettings, flatten
from puma_contact.tasks.tasks import make_task

D_SCALE_BOUND = 4.0  # the largest d_scale searched
SCAN_STEP = 0.05  # d_scale step of the scan that brackets the first infeasible scale
TOLERANCE = 1e-3  # bisection width on d_scale
NOTE = (
    "Feasibility is necessary for exact tracking; it is not a bound on what a controller "
    "does once the limits are violated."
)


def mismatched_rate(t: np.ndarray) -> np.ndarray:
    """d'(t), the analytic time derivative of (65), rad/s^2, for an array of times (N x 3)."""
    s25, c25, s35 = np.sin(2.5 * t), np.cos(2.5 * t), np.sin(3.5 * t)
    return np.column_stack([-2.5 * s25 + 7.0 * s35, -7.0 * s35 - 2.5 * c25, 2.5 * c25 - 7.0 * s35])


def wall_force(settings: Settings, tcp_z: np.ndarray, force: np.ndarray, cartesian: bool) -> np.ndarray:
    """The wall's force on the TCP (N x 3, world frame, N), pointing out of the wall.

    A Cartesian task presses with lambda_d; for a joint-space task it is the environment
    model's force at q_d: k_e times the penetration along the normal, which pulls on the free
    side for the two-sided spring and is clamped at 0 for the plate or a one-sided spring."""
    wall = settings["wall"]
    normal = -WallSettings.of(wall).into  # out of the wall, along world z
    if cartesian:
        magnitude = force
    else:
        penetration = (tcp_z - wall["x_e"]) * -normal
        if wall["model"] == "plate" or wall["one_sided"]:
            penetration = np.maximum(penetration, 0.0)
        magnitude = wall["k_e"] * penetration
    f = np.zeros((len(tcp_z), 3))
    f[:, 2] = normal * magnitude
    return f


@dataclass
class TorqueTerms:
    """tau*(t) as base + s lin + s^2 quad + F_f(q_d' - s d) on the control-tick grid."""

    t: np.ndarray  # s (N)
    q: np.ndarray  # q_d, rad (N x 3)
    qd: np.ndarray  # q_d', rad/s
    d: np.ndarray  # d(t) at d_scale 1, rad/s
    tcp_z: np.ndarray  # desired TCP height, m
    base: np.ndarray  # M q_d'' + h(q_d') + G + tau_d - J^T f_wall, N m
    lin: np.ndarray  # -(M d' + [h(q_d' + d) - h(q_d' - d)] / 2), N m
    quad: np.ndarray  # h(d), N m
    holding: np.ndarray  # G - J^T f_wall: the static holding torque, N m
    friction: dict[str, float]
    limit: np.ndarray  # N m (3)

    def tau(self, s: float) -> np.ndarray:
        """tau*(t) at d_scale s (N x 3), N m."""
        rate = self.qd - s * self.d
        f = self.friction
        friction = disturbances.joint_friction(
            rate.ravel(), f["phi1"], f["gamma1"], f["phi2"], f["gamma2"], f["phi3"], f["gamma3"]
        ).reshape(rate.shape)
        return self.base + s * self.lin + s * s * self.quad + friction

    def margin(self, s: float) -> np.ndarray:
        """limit_i - |tau*_i(t)| (N x 3), N m."""
        return self.limit - np.abs(self.tau(s))

    def feasible(self, s: float) -> bool:
        return bool(self.margin(s).min() >= 0.0)


def robot_model(settings: Settings) -> mujoco.MjModel:
    """The robot alone, armature per robot.motor_inertia, constraints (stops) off."""
    m = load_robot_model()
    if not settings["robot"]["motor_inertia"]:
        m.dof_armature[:] = 0.0
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    return m


def torque_terms(settings: Settings) -> TorqueTerms:
    """Evaluate the inverse dynamics once per control tick over the settings' duration."""
    task = make_task(settings)
    n = round(settings["duration"] / settings["control_period"]) + 1
    t = np.arange(n) * settings["control_period"]
    shift_d, shift_tau = disturbances.time_offsets(settings["disturbance_seed"])
    amplitude = settings["tau_d_amplitude"] * settings["tau_d_scale"]
    refs = [task.reference(float(ti)) for ti in t]
    q = np.array([r.q for r in refs])
    qd = np.array([r.qd for r in refs])
    qdd = np.array([r.qdd for r in refs])
    tcp_z = np.array([r.tcp[2] for r in refs])
    force = np.array([r.force for r in refs])
    d = np.array([disturbances.mismatched_disturbance(float(ti + shift_d)) for ti in t])
    d_rate = mismatched_rate(t + shift_d)
    tau_d = np.array([disturbances.matched_disturbance(float(ti + shift_tau), amplitude) for ti in t])
    f_wall = wall_force(settings, tcp_z, force, task.cartesian)

    m = robot_model(settings)
    data = mujoco.MjData(m)
    tcp = m.site("tcp").id
    jac = np.zeros((3, m.nv))
    gravity, inertial, full, plus, minus, slip = (np.zeros((n, N_JOINTS)) for _ in range(6))
    jt_f = np.zeros((n, N_JOINTS))
    skip_pos = mujoco.mjtStage.mjSTAGE_POS

    def inverse(out: np.ndarray, k: int, vel: np.ndarray, acc: np.ndarray, skip: int) -> None:
        data.qvel[:] = vel
        data.qacc[:] = acc
        mujoco.mj_inverseSkip(m, data, skip, 0)
        out[k] = data.qfrc_inverse

    zero = np.zeros(N_JOINTS)
    for k in range(n):
        data.qpos[:] = q[k]
        inverse(gravity, k, zero, zero, mujoco.mjtStage.mjSTAGE_NONE)
        mujoco.mj_jacSite(m, data, jac, None, tcp)
        jt_f[k] = jac.T @ f_wall[k]
        # Same position from here on: skip the position stage.
        inverse(inertial, k, zero, d_rate[k], skip_pos)
        inverse(full, k, qd[k], qdd[k], skip_pos)
        inverse(plus, k, qd[k] + d[k], zero, skip_pos)
        inverse(minus, k, qd[k] - d[k], zero, skip_pos)
        inverse(slip, k, d[k], zero, skip_pos)
    return TorqueTerms(
        t=t,
        q=q,
        qd=qd,
        d=d,
        tcp_z=tcp_z,
        base=full + tau_d - jt_f,
        lin=-((inertial - gravity) + 0.5 * (plus - minus)),
        quad=slip - gravity,
        holding=gravity - jt_f,
        friction=dict(settings["friction"]),
        limit=np.array(settings["torque_limit"]),
    )


def required_torque(settings: Settings, d_scale: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(t, tau*(t)) at d_scale (the settings' by default): times in s, torques N x 3 in N m."""
    terms = torque_terms(settings)
    return terms.t, terms.tau(settings["d_scale"] if d_scale is None else d_scale)


def search_d_max(terms: TorqueTerms, bound: float = D_SCALE_BOUND) -> float:
    """The largest d_scale s such that every scale in [0, s] is feasible (to TOLERANCE):
    a scan in steps of SCAN_STEP brackets the first infeasible scale, bisection narrows it.
    0 if infeasible at d_scale 0, `bound` if feasible all the way."""
    if not terms.feasible(0.0):
        return 0.0
    low = 0.0
    for high in np.linspace(SCAN_STEP, bound, round(bound / SCAN_STEP)):  # ends at bound
        if not terms.feasible(float(high)):
            break
        low = float(high)
    else:
        return bound
    high = float(high)
    while high - low > TOLERANCE:
        mid = 0.5 * (low + high)
        low, high = (mid, high) if terms.feasible(mid) else (low, mid)
    return low


def d_max_for(settings: Settings) -> float:
    """d_max of these settings (tau_d at their scale): for the sweep figures' vertical line."""
    return search_d_max(torque_terms(settings))


def _worst(terms: TorqueTerms, s: float) -> tuple[list[float], list[float]]:
    margin = terms.margin(s)
    k = margin.argmin(axis=0)
    return [float(margin[k[i], i]) for i in range(N_JOINTS)], [float(terms.t[k[i]]) for i in range(N_JOINTS)]


def _outside_range(settings: Settings, terms: TorqueTerms) -> list[float]:
    """Seconds each joint's desired path spends beyond the joint range (0 with stops off)."""
    if not settings["robot"]["joint_limits"]:
        return [0.0] * N_JOINTS
    low, high = load_robot_model().jnt_range[:N_JOINTS].T
    outside = (terms.q < low) | (terms.q > high)
    return [float(x) for x in outside.sum(axis=0) * settings["control_period"]]


def _off_the_wall(settings: Settings, terms: TorqueTerms, cartesian: bool) -> float:
    """Seconds a Cartesian task's desired TCP is not pressed into the wall's side (a task that
    does not follow wall.side); 0 for joint-space tasks, which may leave the wall."""
    if not cartesian:
        return 0.0
    depth = WallSettings.of(settings["wall"]).into * (terms.tcp_z - settings["wall"]["x_e"])
    return float((depth <= 0.0).sum() * settings["control_period"])


def analyse(settings: Settings) -> dict[str, Any]:
    """Everything `puma-contact feasibility` reports, as a JSON-ready dict."""
    terms = torque_terms(settings)
    d_max = search_d_max(terms)
    worst, when = _worst(terms, settings["d_scale"])
    worst_dmax, when_dmax = _worst(terms, d_max)
    share = np.abs(terms.holding) / terms.limit
    k = share.argmax(axis=0)
    return {
        "d_max": d_max,
        "d_max_at_bound": d_max >= D_SCALE_BOUND,
        "infeasible_at_zero": not terms.feasible(0.0),
        "d_scale_bound": D_SCALE_BOUND,
        "tolerance": TOLERANCE,
        "d_scale": settings["d_scale"],
        "worst_margin": worst,
        "worst_time": when,
        "worst_margin_at_d_max": worst_dmax,
        "worst_time_at_d_max": when_dmax,
        "holding_share": [float(share[k[i], i]) for i in range(N_JOINTS)],
        "holding_time": [float(terms.t[k[i]]) for i in range(N_JOINTS)],
        "torque_limit": terms.limit.tolist(),
        "outside_joint_range": _outside_range(settings, terms),
        "path_off_the_wall": _off_the_wall(settings, terms, make_task(settings).cartesian),
        "ticks": len(terms.t),
        "note": NOTE,
        "settings": flatten(settings),
        "_terms": terms,
    }


def ideal_tracker(settings: Settings) -> dict[str, float | bool]:
    """The metrics of exact joint tracking of the task in this environment, from the task and
    the environment alone: q = q_d at every tick, the force the environment model gives at
    q_d (k_e times the TCP's penetration; clamped at 0 for the plate and a one-sided spring),
    and tau*(t) at the settings' d_scale as the commanded torque (so its saturation share is
    how often exact tracking needs more than the limits). The plate's own inertia and the
    contact's micrometre penetration are left out. One inverse dynamics per tick."""
    from puma_contact.experiment.metrics import compute_metrics  # the run metrics' own definitions
    from puma_contact.recording.signals import BASE_GROUPS, Layout

    n = round(settings["duration"] / settings["control_period"])
    t = np.arange(n) * settings["control_period"]
    ref = make_task(settings).reference_block(t)
    shift_d, shift_tau = disturbances.time_offsets(settings["disturbance_seed"])
    s = settings["d_scale"]
    d = np.array([disturbances.mismatched_disturbance(float(ti + shift_d)) for ti in t])
    rate = ref.qd - s * d  # x2 = q_d' - s d: the links then move along q_d
    accel = ref.qdd - s * mismatched_rate(t + shift_d)
    amplitude = settings["tau_d_amplitude"] * settings["tau_d_scale"]
    f = settings["friction"]
    m = robot_model(settings)
    data = mujoco.MjData(m)
    site, jac = m.site("tcp").id, np.zeros((3, m.nv))
    tau, tcp_z = np.empty((n, N_JOINTS)), np.empty(n)
    for k in range(n):
        data.qpos[:], data.qvel[:], data.qacc[:] = ref.q[k], rate[k], accel[k]
        mujoco.mj_inverse(m, data)
        mujoco.mj_jacSite(m, data, jac, None, site)
        tcp_z[k] = data.site_xpos[site, 2]
        tau[k] = data.qfrc_inverse - jac.T @ wall_force(settings, tcp_z[k : k + 1], ref.force[k : k + 1], False)[0]
    friction = disturbances.joint_friction(
        rate.ravel(), f["phi1"], f["gamma1"], f["phi2"], f["gamma2"], f["phi3"], f["gamma3"]
    )
    tau_d = np.array([disturbances.matched_disturbance(float(ti + shift_tau), amplitude) for ti in t])
    tau += tau_d + friction.reshape(rate.shape)
    wall = WallSettings.of(settings["wall"])
    force = -wall.into * wall_force(settings, tcp_z, ref.force, cartesian=False)[:, 2]
    layout = Layout(BASE_GROUPS)
    rows = np.zeros((n, layout.width))
    cols = layout.slices
    rows[:, cols["t"]] = t[:, None]
    rows[:, cols["q"]] = rows[:, cols["q_d"]] = ref.q
    rows[:, cols["qd"]] = rate
    rows[:, cols["qd_d"]] = ref.qd
    rows[:, cols["force"]] = rows[:, cols["force_model"]] = force[:, None]
    rows[:, cols["deflection"]] = force[:, None] / settings["wall"]["k_e"]
    rows[:, cols["force_d"]] = ref.force[:, None]
    rows[:, cols["tau_cmd"]] = rows[:, cols["tau"]] = tau
    return compute_metrics(rows, layout, settings)


def report(result: dict[str, Any]) -> str:
    """The lines printed by `puma-contact feasibility`."""
    s = result["settings"]
    lines = [
        f"feasibility: scenario {s['scenario']}, task {s['task']}, wall {s['wall.model']} {s['wall.side']}"
        + (f", config {s['config']}" if s["config"] else "")
        + f", {s['duration']:g} s, {result['ticks']} ticks"
    ]
    d_max = result["d_max"]
    if result["infeasible_at_zero"]:
        lines.append(
            "d_max = 0: infeasible even at d_scale 0 (tau_d, friction, gravity and the push alone exceed a limit)"
        )
    elif result["d_max_at_bound"]:
        lines.append(f"d_max >= {d_max:g}: feasible up to the search bound d_scale = {result['d_scale_bound']:g}")
    else:
        lines.append(
            f"d_max = {d_max:.3f} (largest feasible d_scale, to {result['tolerance']:g}; "
            f"tau_d at its scale {s['tau_d_scale']:g} x {s['tau_d_amplitude']:g} N m)"
        )
    lines.append(f"worst margin limit - |tau*| at d_scale {result['d_scale']:g}:")
    for i, (margin, t) in enumerate(zip(result["worst_margin"], result["worst_time"], strict=False)):
        lines.append(f"  joint {i + 1}: {margin:8.2f} N m at t = {t:.3f} s (limit {result['torque_limit'][i]:g})")
    lines.append("static holding torque along the path (d = 0, q' = q'' = 0), largest share of the limit:")
    for i, (share, t) in enumerate(zip(result["holding_share"], result["holding_time"], strict=False)):
        lines.append(f"  joint {i + 1}: {100 * share:6.1f} % at t = {t:.3f} s")
    for i, seconds in enumerate(result["outside_joint_range"]):
        if seconds > 0:
            lines.append(
                f"joint {i + 1}'s desired path is beyond its range for {seconds:.3f} s: exact tracking "
                "is impossible with robot.joint_limits = true, whatever the torque"
            )
    if result["path_off_the_wall"] > 0:
        lines.append(
            f"warning: the task's desired TCP is not pressed into the wall (side {s['wall.side']}) for "
            f"{result['path_off_the_wall']:.3f} s: f_wall = lambda_d there does not describe a real contact"
        )
    lines.append(NOTE)
    return "\n".join(lines)


def write_json(result: dict[str, Any], path: Path) -> None:
    data = {k: v for k, v in result.items() if not k.startswith("_")}
    path.write_text(json.dumps(data, indent=2) + "\n")


def figure(result: dict[str, Any], path: Path) -> None:
    """tau*(t) of each joint against its limits, at d_scale 1 and at d_max."""
    from puma_contact.grid.figures import legend_below, new_figure, provenance_footer, save_figure

    terms: TorqueTerms = result["_terms"]
    s = result["settings"]
    fig, axes = new_figure(N_JOINTS, 1, (8.0, 7.0), sharex=True)
    for i, ax in enumerate(axes[:, 0]):
        ax.plot(terms.t, terms.tau(1.0)[:, i], color="tab:red", lw=0.8, label="d_scale 1")
        ax.plot(
            terms.t, terms.tau(result["d_max"])[:, i], color="tab:blue", lw=0.8, label=f"d_max = {result['d_max']:.3f}"
        )
        limit = terms.limit[i]
        for sign in (1, -1):
            ax.axhline(sign * limit, color="black", ls="--", lw=0.8, label="torque limit" if sign == 1 else None)
        ax.set_ylabel(rf"joint {i + 1}: $\tau^*$ [N m]")
        extent = max(1.3 * limit, 1.05 * np.abs(terms.tau(1.0)[:, i]).max())
        ax.set_ylim(-extent, extent)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    legend_below(fig, axes)
    fig.suptitle(
        rf"Torque for exact tracking $\tau^*(t)$: scenario {s['scenario']}, task {s['task']}, "
        f"wall {s['wall.model']} {s['wall.side']}",
        fontsize=10,
    )
    save_figure(fig, path, f"{NOTE}\n{provenance_footer(s)}")
