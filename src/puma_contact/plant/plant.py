"""The plant: MuJoCo scene, wall, disturbances and sensors (EXPERIMENT.md sections 2-3, 11).

Equation (1), M q'' + C q' + G + tau_d + F_f = tau + J^T lambda: MuJoCo integrates M, C, G
and the contact; every physics step the plant adds -(tau_d + F_f) as an applied joint force.

The mismatched slip of (4), x1' = x2 + d, is motion, not a jump of the positions between
steps: MuJoCo's joint velocity is the links' own, x2 + s, where s is the slip rate (the mean
of d over the step, so that the positions take the exact integral of d). The contact, the
plate and the joint stops therefore see the links move as they do. x2 keeps the paper's
dynamics: `apply_slip` adds M (s_next - s) / h, which moves the slip rate on to the next
step's, and C(q, x2 + s)(x2 + s) - C(q, x2) x2, which takes MuJoCo's bias force at the links'
velocity back to (1)'s at x2. The joint-rate sensor reads x2 (`motor_velocity`).
Controllers see only `measure()`.

A physics step is MuJoCo's own two halves with the plant's parts around them:
`apply_disturbances` (tau_d, F_f, the step's slip rate), `mj_step1` (kinematics and
velocities; MuJoCo's control callback runs at its end, and so does the compiled loop's
control tick), `apply_slip`, `apply_wall` (the `spring` environment's force from the
current TCP position), `mj_step2` (actuation, contact, integration), `after_step` (the slip
rate moves on, the force sensor). The parts are compiled functions on the arrays of
`PlantArrays`, called by the compiled loop and by `Plant.step` alike.

Wall models (`wall.model`): `plate`, a spring-mounted plate body touched through a stiff
MuJoCo contact, measured by the scene's contact sensor; `spring`, the paper's own
lambda = k_e (x_z - x_e) along the wall normal on the TCP (two-sided, or clamped at 0 with
`wall.one_sided`). `wall.side`: `above` (the face at x_e looks down, pressed upward) or
`below` (a table, pressed downward).
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np
from numba import njit

from puma_contact.interfaces import Measurement
from puma_contact.plant import disturbances
from puma_contact.plant.walls import plate_damping
from puma_contact.robot.geometry import plate_origin_z
from puma_contact.robot.mjc import MjFunctions, ccall, mj_functions
from puma_contact.robot.model import N_JOINTS, load_scene_model
from puma_contact.settings import PlantSettings, WallSettings

# Slots of PlantArrays.scalars.
TIME, FORCE, SLIP_TIME, WALL_FORCE = range(4)
PLATE_TRAVEL = 0.5  # m: the plate's slide range (scene.xml, compliant_wall's travel), towards the inside of the wall


class PlantArrays(NamedTuple):
    """The plant's MuJoCo pointers, views of its MjData, its parameters and its own state."""

    m: int
    d: int
    qpos: np.ndarray  # views of MjData
    qvel: np.ndarray
    ctrl: np.ndarray
    qfrc_applied: np.ndarray
    qfrc_bias: np.ndarray
    xfrc_applied: np.ndarray
    xipos: np.ndarray
    site_xpos: np.ndarray
    sensordata: np.ndarray
    dt: float
    friction: np.ndarray  # phi1, gamma1, phi2, gamma2, phi3, gamma3 of (2)
    tau_d_amplitude: float
    d_scale: float
    shift_d: float  # time shifts of d(t) and tau_d(t) (disturbance_seed)
    shift_tau: float
    spring: bool  # wall.model = spring
    one_sided: bool
    into: float  # +1: the wall is above (pressed upward); -1: below
    x_e: float
    k_e: float
    tcp_site: int
    probe_body: int
    plate_qpos: int
    scalars: np.ndarray  # TIME, FORCE, SLIP_TIME, WALL_FORCE
    slip_start: np.ndarray  # antiderivative of d at SLIP_TIME
    slip_rate: np.ndarray  # s: the slip rate in MuJoCo's joint velocity, rad/s
    slip_next: np.ndarray  # the slip rate of the step under way: its mean of d, rad/s
    work: np.ndarray  # (3, nv): apply_slip's buffers
    truth: np.ndarray  # d, tau_d, F_f of the step under way (plant only)


@njit(cache=True, inline="always")
def motor_velocity(pl: PlantArrays, out: np.ndarray) -> np.ndarray:
    """x2 of (4), the joint rate the friction and the rate sensor see: the links' velocity
    (MuJoCo's) less the slip rate in it."""
    for i in range(N_JOINTS):
        out[i] = pl.qvel[i] - pl.slip_rate[i]
    return out


@njit(cache=True, inline="always")
def apply_disturbances(pl: PlantArrays) -> None:
    """Before the step: tau_d (66)/(67) and the friction F_f (2) at x2 applied as
    -(tau_d + F_f) in (1); d (65), scaled by d_scale, kept as ground truth; the step's slip rate."""
    t0 = pl.scalars[TIME]
    f = pl.friction
    d, tau_d, friction = pl.truth[:3], pl.truth[3:6], pl.truth[6:]
    disturbances.joint_friction(motor_velocity(pl, pl.work[0, :N_JOINTS]), f[0], f[1], f[2], f[3], f[4], f[5], friction)
    disturbances.matched_disturbance(t0 + pl.shift_tau, pl.tau_d_amplitude, tau_d)
    disturbances.mismatched_disturbance(t0 + pl.shift_d, d)
    for i in range(N_JOINTS):
        pl.qfrc_applied[i] = -(tau_d[i] + friction[i])
        d[i] = pl.d_scale * d[i]
    if pl.d_scale != 0.0:
        slip_over_step(pl, t0)


@njit(cache=True, inline="always")
def slip_over_step(pl: PlantArrays, t0: float) -> None:
    """The slip rate of the step from t0: d_scale times the exact integral of d over it, per dt."""
    td = t0 + pl.shift_d
    # The antiderivative at the step's end is the next step's start: keep it.
    if pl.scalars[SLIP_TIME] != td:
        disturbances.mismatched_integral(td, pl.slip_start)
    start0, start1, start2 = pl.slip_start[0], pl.slip_start[1], pl.slip_start[2]
    pl.scalars[SLIP_TIME] = t0 + pl.dt + pl.shift_d  # as MuJoCo advances d->time
    end = disturbances.mismatched_integral(pl.scalars[SLIP_TIME], pl.slip_start)
    scale = pl.d_scale / pl.dt
    pl.slip_next[0] = scale * (end[0] - start0)
    pl.slip_next[1] = scale * (end[1] - start1)
    pl.slip_next[2] = scale * (end[2] - start2)


@njit(cache=True, inline="always")
def apply_slip(fns: MjFunctions, pl: PlantArrays) -> None:
    """After the velocities: the generalised force that keeps (1) for x2 while MuJoCo's joint
    velocity is the links', x2 + s.

    M (s_next - s) / h takes the links' velocity to x2 + s_next by the step's end, so that
    the positions advance by h (x2 + s_next): x2's own step plus the exact slip. MuJoCo's
    bias force is C(q, x2 + s)(x2 + s) + G; adding it and subtracting the RNE at x2 leaves
    (1)'s C(q, x2) x2 + G.
    """
    if pl.d_scale == 0.0:
        return
    change, inertial, bias = pl.work[0], pl.work[1], pl.work[2]
    change[:] = 0.0
    for i in range(N_JOINTS):
        change[i] = (pl.slip_next[i] - pl.slip_rate[i]) / pl.dt
    ccall(fns.mul_m, (pl.m, pl.d, inertial.ctypes.data, change.ctypes.data))
    v0, v1, v2 = pl.qvel[0], pl.qvel[1], pl.qvel[2]
    motor_velocity(pl, pl.qvel)
    ccall(fns.com_vel, (pl.m, pl.d))
    ccall(fns.rne, (pl.m, pl.d, np.int32(0), bias.ctypes.data))
    pl.qvel[0], pl.qvel[1], pl.qvel[2] = v0, v1, v2  # exactly as mj_step1 saw them
    ccall(fns.com_vel, (pl.m, pl.d))
    for i in range(N_JOINTS):
        pl.qfrc_applied[i] += inertial[i] + pl.qfrc_bias[i] - bias[i]


@njit(cache=True, inline="always")
def penetration(pl: PlantArrays) -> float:
    """How far the TCP is inside the wall along its normal, m (negative on the free side)."""
    return pl.into * (pl.site_xpos[pl.tcp_site, 2] - pl.x_e)


@njit(cache=True, inline="always")
def spring_force(pl: PlantArrays) -> float:
    """lambda = k_e (x_z - x_e) along the wall normal, the paper's environment; >= 0 if one-sided."""
    force = pl.k_e * penetration(pl)
    return max(force, 0.0) if pl.one_sided else force


@njit(cache=True, inline="always")
def apply_wall(pl: PlantArrays) -> None:
    """After the kinematics: the spring environment pushes the TCP out of the wall.

    `xfrc_applied` acts at the body's centre of mass, so the force at the TCP comes with the
    moment (p_tcp - p_com) x F.
    """
    if not pl.spring:
        return
    force = spring_force(pl)
    pl.scalars[WALL_FORCE] = force
    fz = -pl.into * force
    arm = pl.site_xpos[pl.tcp_site] - pl.xipos[pl.probe_body]
    pl.xfrc_applied[pl.probe_body, :] = 0.0
    pl.xfrc_applied[pl.probe_body, 2] = fz
    pl.xfrc_applied[pl.probe_body, 3] = arm[1] * fz
    pl.xfrc_applied[pl.probe_body, 4] = -arm[0] * fz


@njit(cache=True, inline="always")
def after_step(pl: PlantArrays) -> None:
    """After the step: the clock, the slip rate of the step just taken, the force sensor."""
    pl.scalars[TIME] = pl.scalars[TIME] + pl.dt  # as MuJoCo advances d->time
    if pl.d_scale != 0.0:
        pl.slip_rate[:] = pl.slip_next
    if pl.spring:
        pl.scalars[FORCE] = pl.scalars[WALL_FORCE]
    else:
        # Contact sensor slots (found, force x, y, z in the contact frame): sum of the normals.
        total = 0.0
        for i in range(pl.sensordata.size // 4):
            total += pl.sensordata[4 * i + 1]
        pl.scalars[FORCE] = max(total, 0.0)


@njit(cache=True, inline="always")
def wall_deflection(pl: PlantArrays) -> float:
    """How far the wall is pushed in, m: the plate's travel, or the spring's penetration."""
    return penetration(pl) if pl.spring else pl.into * pl.qpos[pl.plate_qpos]


@njit(cache=True, inline="always")
def model_force(pl: PlantArrays) -> float:
    """The environment model's force k_e * deflection, N (clamped as the spring is)."""
    return spring_force(pl) if pl.spring else pl.k_e * wall_deflection(pl)


class Plant:
    """The simulated robot pressing the wall."""

    def __init__(self, config: PlantSettings) -> None:
        self.model = load_scene_model()
        self.data = mujoco.MjData(self.model)
        m = self.model
        wall = config.wall
        self._plate_body = m.body("plate").id
        self._plate_joint = m.joint("plate_z")
        self._plate_qpos = int(self._plate_joint.qposadr[0])
        self._tip = m.geom("probe_tip").id
        self._tcp = m.site("tcp").id
        self.into = wall.into
        self.spring = wall.model == "spring"
        m.opt.timestep = config.dt
        self._place_plate(wall)
        pair = m.pair("probe_plate").id
        if wall.friction > 0:
            m.pair_dim[pair] = 3
            m.pair_friction[pair, :2] = wall.friction
        if self.spring:
            # No plate in the loop: the environment is the force on the TCP alone.
            m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        if not config.motor_inertia:
            m.dof_armature[:N_JOINTS] = 0.0
        self.joint_limits = config.joint_limits
        if not self.joint_limits:
            m.jnt_limited[:N_JOINTS] = 0
        self.x_e = wall.x_e
        self.k_e = wall.k_e
        self.torque_limit = np.array(config.torque_limit, dtype=float)
        m.actuator_ctrlrange[:N_JOINTS] = np.column_stack([-self.torque_limit, self.torque_limit])
        shift_d, shift_tau = disturbances.time_offsets(config.disturbance_seed)
        d = self.data
        self.fns = mj_functions()
        self.arrays = PlantArrays(
            m._address,
            d._address,
            d.qpos,
            d.qvel,
            d.ctrl,
            d.qfrc_applied,
            d.qfrc_bias,
            d.xfrc_applied,
            d.xipos,
            d.site_xpos,
            d.sensordata,
            config.dt,
            np.array(config.friction, dtype=float),
            config.tau_d_amplitude,
            config.d_scale,
            shift_d,
            shift_tau,
            self.spring,
            wall.one_sided,
            self.into,
            float(self.x_e),
            float(self.k_e),
            self._tcp,
            int(m.site_bodyid[self._tcp]),
            self._plate_qpos,
            np.zeros(4),
            np.zeros(N_JOINTS),
            np.zeros(N_JOINTS),
            np.zeros(N_JOINTS),
            np.zeros((3, m.nv)),
            np.zeros(3 * N_JOINTS),
        )
        self._warnings = self.data.warning.number

    def _place_plate(self, wall: WallSettings) -> None:
        """The plate's face at z = x_e, on the robot's side; it deflects into the wall only."""
        m = self.model
        m.body_pos[self._plate_body, 2] = plate_origin_z(m, wall)
        travel = PLATE_TRAVEL * self.into
        m.jnt_range[self._plate_joint.id] = sorted((0.0, travel))
        m.jnt_stiffness[self._plate_joint.id] = wall.k_e
        plate_mass = m.body_subtreemass[self._plate_body]
        damping = plate_damping(wall.k_e, float(plate_mass), None, wall.damping_ratio)
        m.dof_damping[self._plate_joint.dofadr[0]] = damping

    # Named accessors.
    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def truth(self) -> np.ndarray:
        return self.arrays.truth

    def tcp_position(self) -> np.ndarray:
        return self.data.site_xpos[self._tcp].copy()

    def plate_deflection(self) -> float:
        """How far the wall is pushed in, m: the plate's travel, or the spring's penetration."""
        return float(wall_deflection(self.arrays))

    def model_force(self) -> float:
        """The environment model's force k_e * deflection, N."""
        return float(model_force(self.arrays))

    def wall_force(self) -> float:
        """Measured interaction force of the last completed step, N (the plate's: >= 0)."""
        return float(self.arrays.scalars[FORCE])

    def reset(self, q0: np.ndarray) -> None:
        """Start at q0 with x2 = 0 (the links move with the slip); if the probe would start
        inside the plate, deflect the plate."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:N_JOINTS] = q0
        self.set_motion(d.time, np.zeros(N_JOINTS))
        mujoco.mj_kinematics(m, d)
        tip_front = d.geom_xpos[self._tip, 2] + self.into * m.geom_size[self._tip, 0]
        d.qpos[self._plate_qpos] = self.into * max(0.0, self.into * (tip_front - self.x_e))
        mujoco.mj_forward(m, d)
        s = self.arrays.scalars
        s[TIME], s[FORCE], s[SLIP_TIME], s[WALL_FORCE] = d.time, 0.0, -1.0, 0.0

    def set_motion(self, t: float, qd: np.ndarray) -> None:
        """Set the clock to t and the motors' rate x2 to qd; the links then move at x2 plus
        the slip rate at t (call `mujoco.mj_forward` after changing the state)."""
        pl = self.arrays
        self.data.time = t
        pl.slip_rate[:] = pl.d_scale * disturbances.mismatched_disturbance(t + pl.shift_d)
        self.data.qvel[:N_JOINTS] = qd + pl.slip_rate
        self.sync_clock()

    def measure(self) -> Measurement:
        d = self.data
        qd = motor_velocity(self.arrays, np.empty(N_JOINTS))
        return Measurement(float(d.time), d.qpos[:N_JOINTS].copy(), qd, self.wall_force())

    def actuate(self, torque: np.ndarray) -> None:
        """Set the motor torques (already saturated by the loop); held until changed."""
        self.data.ctrl[:N_JOINTS] = torque

    def step(self) -> None:
        """One physics step with the disturbances and the slip.

        MuJoCo's control callback, if one is installed, runs inside `mj_step1`."""
        pl = self.arrays
        self.sync_clock()
        apply_disturbances(pl)
        mujoco.mj_step1(self.model, self.data)
        apply_slip(self.fns, pl)
        apply_wall(pl)
        mujoco.mj_step2(self.model, self.data)
        after_step(pl)

    def sync_clock(self) -> None:
        """The compiled parts keep their own copy of MuJoCo's clock (d->time is not an
        array they can see); take it from MjData, where Python may have set it."""
        self.arrays.scalars[TIME] = self.data.time

    def fatal_warnings(self) -> np.ndarray:
        """MuJoCo's warning counters (a view; see faults.FATAL_WARNINGS)."""
        return self._warnings
