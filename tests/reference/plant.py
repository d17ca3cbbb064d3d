"""The plant: MuJoCo scene, wall, disturbances and sensors (EXPERIMENT.md sections 2-3).

Equation (1), M q'' + C q' + G + tau_d + F_f = tau + J^T lambda: MuJoCo integrates M, C, G
and the contact; every physics step the plant adds -(tau_d + F_f) as an applied joint force.
The mismatched slip of (4), x1' = x2 + d, is motion: MuJoCo's joint velocity is the links'
own, x2 + s, with s the step's mean slip rate; a generalised force keeps (1) for x2 (see
`_slip_force`). Controllers see only `measure()`.

The slip as motion replaced the slip as a jump of the positions after each step (issue 21),
here and in the package alike; the rest of this copy is frozen.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from puma_contact.settings import Settings
from reference import disturbances
from reference.model import N_JOINTS, load_scene_model


class Measurement(NamedTuple):
    """What a controller may know: time, encoder angles (slip included), joint rates, force.

    A named tuple: made once per tick, it must be cheap to build."""

    t: float
    q: np.ndarray
    qd: np.ndarray
    force: float


class Plant:
    """The simulated robot pressing the spring-mounted plate."""

    def __init__(self, settings: Settings) -> None:
        self.model = load_scene_model()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._plate_body = m.body("plate").id
        self._plate_joint = m.joint("plate_z")
        self._plate_qpos = int(self._plate_joint.qposadr[0])
        self._tip = m.geom("probe_tip").id
        self._tcp = m.site("tcp").id
        wall = settings["wall"]
        m.opt.timestep = settings["dt"]
        m.body_pos[self._plate_body, 2] = wall["x_e"]
        m.jnt_stiffness[self._plate_joint.id] = wall["k_e"]
        plate_mass = m.body_subtreemass[self._plate_body]
        m.dof_damping[self._plate_joint.dofadr[0]] = wall["damping_ratio"] * 2.0 * np.sqrt(wall["k_e"] * plate_mass)
        pair = m.pair("probe_plate").id
        if wall["friction"] > 0:
            m.pair_dim[pair] = 3
            m.pair_friction[pair, :2] = wall["friction"]
        self._q_range = m.jnt_range[:N_JOINTS].copy()
        self.x_e = wall["x_e"]
        self.k_e = wall["k_e"]
        self.torque_limit = np.array(settings["torque_limit"])
        m.actuator_ctrlrange[:N_JOINTS] = np.column_stack([-self.torque_limit, self.torque_limit])
        self._friction = settings["friction"]
        self._tau_d_amplitude = settings["tau_d_amplitude"] * settings["tau_d_scale"]
        self._d_scale = settings["d_scale"]
        self._shift_d, self._shift_tau = disturbances.time_offsets(settings["disturbance_seed"])
        self._force = 0.0
        self._contact_force = np.zeros(6)
        self._slip_time = -1.0  # time (shifted) at which _slip_start was evaluated
        self._slip_start = np.zeros(N_JOINTS)
        self._slip_rate = np.zeros(N_JOINTS)  # s in MuJoCo's joint velocity x2 + s
        self._bias = np.zeros(self.model.nv)
        self._inertial = np.zeros(self.model.nv)
        self.truth = np.zeros(3 * N_JOINTS)  # d, tau_d, F_f of the step under way (plant only)

    # Named accessors.
    @property
    def time(self) -> float:
        return float(self.data.time)

    def tcp_position(self) -> np.ndarray:
        return self.data.site_xpos[self._tcp].copy()

    def joints_at_limit(self) -> int:
        """How many of joints 1-3 are at or beyond an end of their range (the stop pushes back)."""
        q = self.data.qpos[:N_JOINTS]
        return int(np.sum((q <= self._q_range[:, 0]) | (q >= self._q_range[:, 1])))

    def joint_limit_excess(self) -> np.ndarray:
        """How far each of joints 1-3 is beyond its range (0 inside), rad."""
        q = self.data.qpos[:N_JOINTS]
        return np.maximum(self._q_range[:, 0] - q, 0.0) + np.maximum(q - self._q_range[:, 1], 0.0)

    def plate_at_upper_stop(self, margin: float) -> bool:
        """Whether the plate is within `margin` of its upper stop."""
        return self.plate_deflection() >= self._plate_joint.range[1] - margin

    def plate_travel(self) -> float:
        return float(self._plate_joint.range[1])

    def plate_deflection(self) -> float:
        return float(self.data.qpos[self._plate_qpos])

    def model_force(self) -> float:
        """The environment model's force k_e * deflection, N."""
        return self.k_e * self.plate_deflection()

    def wall_force(self) -> float:
        """Measured interaction force: the probe-plate contact normal force, N, >= 0."""
        return self._force

    def reset(self, q0: np.ndarray) -> None:
        """Start at rest at q0; if the probe would start inside the plate, deflect the plate."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:N_JOINTS] = q0
        self._slip_rate = self._d_scale * disturbances.mismatched_disturbance(d.time + self._shift_d)
        d.qvel[:N_JOINTS] = self._slip_rate
        mujoco.mj_kinematics(m, d)
        tip_top = d.geom_xpos[self._tip, 2] + m.geom_size[self._tip, 0]
        d.qpos[self._plate_qpos] = max(0.0, tip_top - self.x_e)
        mujoco.mj_forward(m, d)
        self._force = 0.0
        self._slip_time = -1.0

    def measure(self) -> Measurement:
        d = self.data
        return Measurement(float(d.time), d.qpos[:N_JOINTS].copy(), d.qvel[:N_JOINTS] - self._slip_rate, self._force)

    def actuate(self, torque: np.ndarray) -> None:
        """Set the motor torques (already saturated by the loop); held until changed."""
        self.data.ctrl[:N_JOINTS] = torque

    def step(self) -> None:
        """One physics step with the matched disturbances and the mismatched slip."""
        m, d = self.model, self.data
        t0 = d.time
        qd = d.qvel[:N_JOINTS] - self._slip_rate
        friction = disturbances.joint_friction(qd, **self._friction)
        tau_d = disturbances.matched_disturbance(t0 + self._shift_tau, self._tau_d_amplitude)
        d.qfrc_applied[:N_JOINTS] = -(tau_d + friction)
        td = t0 + self._shift_d
        self.truth[:3] = self._d_scale * disturbances.mismatched_disturbance(td)
        self.truth[3:6] = tau_d
        self.truth[6:] = friction
        slip_next = self._slip_rate
        if self._d_scale:
            # The antiderivative at the step's end is the next step's start: keep it.
            start = self._slip_start if self._slip_time == td else disturbances.mismatched_integral(td)
            self._slip_time = t0 + m.opt.timestep + self._shift_d
            self._slip_start = disturbances.mismatched_integral(self._slip_time)
            slip_next = self._d_scale * (self._slip_start - start) / m.opt.timestep
        mujoco.mj_step1(m, d)
        if self._d_scale:
            d.qfrc_applied[:N_JOINTS] += self._slip_force(slip_next)
        mujoco.mj_step2(m, d)
        self._slip_rate = slip_next
        self._force = self._read_contact_force()

    def _slip_force(self, slip_next: np.ndarray) -> np.ndarray:
        """M (s_next - s) / h, so that the links end the step at x2 + s_next, plus MuJoCo's bias
        at the links' velocity less (1)'s at x2."""
        m, d = self.model, self.data
        change = np.zeros(m.nv)
        change[:N_JOINTS] = (slip_next - self._slip_rate) / m.opt.timestep
        mujoco.mj_mulM(m, d, self._inertial, change)
        links = d.qvel.copy()
        d.qvel[:N_JOINTS] = links[:N_JOINTS] - self._slip_rate
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, self._bias)
        d.qvel[:] = links
        mujoco.mj_comVel(m, d)
        return (self._inertial + d.qfrc_bias - self._bias)[:N_JOINTS]

    def _read_contact_force(self) -> float:
        """Sum of the contact normal forces of the step just taken."""
        total = 0.0
        for i in range(self.data.ncon):
            mujoco.mj_contactForce(self.model, self.data, i, self._contact_force)
            total += self._contact_force[0]
        return max(total, 0.0)
