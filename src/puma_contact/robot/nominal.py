"""The nominal model's compiled terms: M0, G0, TCP and J (`nominal_update`), C0(q, q')v.

Functions compiled by numba that call MuJoCo's C functions on the nominal model's own MjData
(model.py's `NominalArrays`) or, with the setting `nominal = "closed_form"`, evaluate the
closed form of robot/closed_form.py; the compiled loop calls them directly, and
`NominalModel` calls the same functions from Python. Apart from model.py so that commands which only load the
model (`info`, the tasks' geometry) do not import numba.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from puma_contact.interfaces import Nominal
from puma_contact.robot.closed_form import closed_form_update, closed_form_velocity_product
from puma_contact.robot.mjc import MjFunctions, ccall
from puma_contact.robot.model import N_JOINTS, NominalArrays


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
