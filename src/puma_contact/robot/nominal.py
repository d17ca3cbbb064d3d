"""The nominal model's compiled terms: M0, G0, TCP and J (`nominal_update`), C0(q, q')v,
and `NominalModel`, which calls them from Python.

Functions compiled by numba that call MuJoCo's C functions on the nominal model's own MjData
(model.py's `NominalArrays`) or, with the setting `nominal = "closed_form"`, evaluate the
closed form of robot/closed_form.py; the compiled loop calls them directly. Apart from
model.py so that commands which only load the model (`info`, the tasks' geometry) do not
import numba.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numba import njit

from puma_contact.interfaces import Nominal
from puma_contact.robot.closed_form import closed_form_constants, closed_form_update, closed_form_velocity_product
from puma_contact.robot.mjc import MjFunctions, ccall, mj_functions
from puma_contact.robot.model import N_JOINTS, NominalArrays, load_robot_model


@njit(cache=True, inline="always")
def nominal_update(fns: MjFunctions, nom: NominalArrays, q: np.ndarray, qd: np.ndarray) -> None:
    """Evaluate M0, G0, the TCP position and its translational Jacobian at (q, q')."""
    nom.qd[:] = qd
    if nom.method == Nominal.closed_form:
        closed_form_update(nom.closed_form, q, nom.full_m, nom.gravity, nom.tcp, nom.jac)
        for i in range(N_JOINTS):
            for j in range(N_JOINTS):
                nom.M[i, j] = nom.scales[0] * nom.full_m[i, j]
            nom.G[i] = nom.scales[2] * nom.gravity[i]
        return
    nom.qpos[:] = q
    nom.qvel[:] = 0.0
    ccall(fns.kinematics, (nom.m, nom.d))
    ccall(fns.com_pos, (nom.m, nom.d))
    ccall(fns.crb, (nom.m, nom.d))
    ccall(fns.full_m, (nom.m, nom.d, nom.full_m.ctypes.data))
    # With q' = 0 the bias force is gravity alone.
    ccall(fns.com_vel, (nom.m, nom.d))
    ccall(fns.rne, (nom.m, nom.d, np.int32(0), nom.bias.ctypes.data))
    ccall(fns.jac_site, (nom.m, nom.d, nom.jacp.ctypes.data, np.int64(0), nom.tcp_site))
    for i in range(N_JOINTS):
        for j in range(N_JOINTS):
            nom.M[i, j] = nom.scales[0] * nom.full_m[i, j]
            nom.jac[i, j] = nom.jacp[i, j]
        nom.gravity[i] = nom.bias[i]
        nom.G[i] = nom.scales[2] * nom.bias[i]
        nom.tcp[i] = nom.site_xpos[nom.tcp_site, i]


@njit(cache=True, inline="always")
def nominal_bias(fns: MjFunctions, nom: NominalArrays) -> None:
    """MuJoCo's bias force (C(q, x) x + G) at the velocity in nom.qvel, unscaled, into nom.bias."""
    if nom.method == Nominal.closed_form:
        closed_form_velocity_product(nom.closed_form, nom.qvel, nom.bias)
        for i in range(N_JOINTS):
            nom.bias[i] += nom.gravity[i]
        return
    ccall(fns.com_vel, (nom.m, nom.d))
    ccall(fns.rne, (nom.m, nom.d, np.int32(0), nom.bias.ctypes.data))


@njit(cache=True)
def nominal_coriolis(fns: MjFunctions, nom: NominalArrays, v: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """C0(q, q') v in Christoffel form: [h(q' + v) - h(q' - v)] / 4.

    h(x) = C(q, x) x is quadratic in x, so the difference is exact; gravity cancels in it.
    """
    if out is None:
        out = np.empty(N_JOINTS)
    for i in range(N_JOINTS):
        nom.qvel[i] = nom.qd[i] + v[i]
    if nom.method == Nominal.closed_form:  # h alone: no gravity to cancel
        closed_form_velocity_product(nom.closed_form, nom.qvel, nom.plus)
        for i in range(N_JOINTS):
            nom.qvel[i] = nom.qd[i] - v[i]
        closed_form_velocity_product(nom.closed_form, nom.qvel, nom.bias)
    else:
        nominal_bias(fns, nom)
        nom.plus[:] = nom.bias
        for i in range(N_JOINTS):
            nom.qvel[i] = nom.qd[i] - v[i]
        nominal_bias(fns, nom)
    for i in range(N_JOINTS):
        out[i] = nom.scales[1] * 0.25 * (nom.plus[i] - nom.bias[i])
    return out


@njit(cache=True)
def nominal_coriolis_qd(fns: MjFunctions, nom: NominalArrays, out: np.ndarray | None = None) -> np.ndarray:
    """C0(q, q') q', the Coriolis and centrifugal torque at the measured velocity."""
    if out is None:
        out = np.empty(N_JOINTS)
    if nom.method == Nominal.closed_form:
        closed_form_velocity_product(nom.closed_form, nom.qd, nom.bias)
        for i in range(N_JOINTS):
            out[i] = nom.scales[1] * nom.bias[i]
        return out
    nom.qvel[:] = nom.qd
    nominal_bias(fns, nom)
    for i in range(N_JOINTS):
        out[i] = nom.scales[1] * (nom.bias[i] - nom.gravity[i])
    return out


class NominalModel:
    """Rigid-body terms of joints 1-3 at a given (q, q'), with the uncertainty scaling of (7).

    Call `update(q, qd)` once per control tick, then read `M`, `G`, `tcp`, `jac` and call
    `coriolis(v)` for C0(q, q') v. `motor_inertia=False` removes the armature Jm G^2 from
    the model (EXPERIMENT.md section 11). `method` is a `Nominal` name: MuJoCo's passes
    (the reference) or the closed form.
    """

    def __init__(
        self, dM: float = 0.0, dC: float = 0.0, dG: float = 0.0, motor_inertia: bool = True, method: str = "rne"
    ) -> None:
        self._m = load_robot_model()
        if not motor_inertia:
            self._m.dof_armature[:] = 0.0
        self._d = mujoco.MjData(self._m)
        self.fns = mj_functions()
        nv = self._m.nv
        tcp_site = self._m.site("tcp").id
        self.arrays = NominalArrays(
            self._m._address,
            self._d._address,
            self._d.qpos,
            self._d.qvel,
            self._d.site_xpos,
            np.int32(tcp_site),
            np.array([1.0 - dM, 1.0 - dC, 1.0 - dG]),
            np.zeros((nv, nv)),
            np.zeros((3, nv)),
            np.zeros(nv),
            np.zeros(nv),
            np.zeros(N_JOINTS),
            np.zeros(N_JOINTS),
            np.zeros((N_JOINTS, N_JOINTS)),
            np.zeros(N_JOINTS),
            np.zeros(3),
            np.zeros((3, N_JOINTS)),
            int(Nominal[method]),
            closed_form_constants(self._m, tcp_site),
        )

    @property
    def M(self) -> np.ndarray:
        return self.arrays.M

    @property
    def G(self) -> np.ndarray:
        return self.arrays.G

    @property
    def tcp(self) -> np.ndarray:
        return self.arrays.tcp

    @property
    def jac(self) -> np.ndarray:
        return self.arrays.jac

    def update(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Evaluate M0, G0, the TCP position and its translational Jacobian at (q, q')."""
        nominal_update(self.fns, self.arrays, np.asarray(q, dtype=float), np.asarray(qd, dtype=float))

    def coriolis(self, v: np.ndarray) -> np.ndarray:
        """C0(q, q') v (see `nominal_coriolis`)."""
        return nominal_coriolis(self.fns, self.arrays, np.asarray(v, dtype=float))

    def coriolis_qd(self) -> np.ndarray:
        """C0(q, q') q', the Coriolis and centrifugal torque at the measured velocity."""
        return nominal_coriolis_qd(self.fns, self.arrays)
