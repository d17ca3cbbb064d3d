"""M, C(q, x) x, G, the TCP and its Jacobian of the 3-joint arm in closed form, without MuJoCo's passes.

The sums are the textbook ones over the moving bodies k and joints j <= k (z_j the joint's
axis and p_j its anchor in the world, c_k the body's centre of mass, I_k its inertia in the
world, g gravity):

  M_ij = sum_k>=max(i,j) m_k (z_i x (c_k - p_i)) . (z_j x (c_k - p_j)) + z_i . I_k z_j  (+ armature_i on i = j)
  G_j  = -z_j . sum_k>=j (c_k - p_j) x m_k g
  h_j(x) = C(q, x) x = z_j . sum_k>=j [(c_k - p_j) x m_k a_k + I_k alpha_k + w_k x I_k w_k]

with w_k = sum_j<=k x_j z_j and, at zero joint acceleration, alpha_k = sum_j<=k x_j (w_j-1 x z_j)
and a_k the centre of mass's acceleration (z_j is fixed in body j - 1, so z_j' = w_j-1 x z_j).

Every constant comes from the MuJoCo model at q = 0 (`closed_form_constants`): each jointed
body's pose relative to the previous one, its axis, and the mass, centre of mass and
inertia of it and the bodies welded to it (the locked wrist and the probe) lumped together.
The MuJoCo passes (robot/model.py) stay the reference it is tested against
(tests/robot/test_closed_form.py).
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np
from numba import njit

N = 3  # jointed bodies, one hinge each, in a chain


class ClosedForm(NamedTuple):
    """The closed form's constants (from the model) and per-update work arrays."""

    axis: np.ndarray  # (N, 3) joint axis in its body's frame
    rot: np.ndarray  # (N, 3, 3) body frame at q = 0 in the previous jointed body's (world for the first)
    pos: np.ndarray  # (N, 3) its origin (the joint's anchor) there
    mass: np.ndarray  # (N,) lumped mass
    com: np.ndarray  # (N, 3) lumped centre of mass in the body's frame
    inertia: np.ndarray  # (N, 3, 3) lumped inertia about it, in the body's frame
    armature: np.ndarray  # (N,)
    gravity: np.ndarray  # (3,)
    tcp: np.ndarray  # (3,) the TCP site in the last body's frame
    # Work arrays of the last update, in the world frame:
    frame: np.ndarray  # (N, 3, 3) body rotations
    anchor: np.ndarray  # (N, 3) p_j
    z: np.ndarray  # (N, 3) z_j
    c: np.ndarray  # (N, 3) c_k
    inertia_w: np.ndarray  # (N, 3, 3) I_k


def _owner(m: mujoco.MjModel, body: int) -> int:
    """The jointed body that `body` moves with (itself, or its nearest jointed ancestor)."""
    while body != 0 and m.body_jntnum[body] == 0:
        body = int(m.body_parentid[body])
    return body


def closed_form_constants(m: mujoco.MjModel, site: int) -> ClosedForm:
    """The constants of the closed form, from the model's own kinematic and inertial data."""
    hinge = int(mujoco.mjtJoint.mjJNT_HINGE)
    bodies = [int(b) for b in m.jnt_bodyid]
    if m.njnt != N or m.nv != N or any(int(t) != hinge for t in m.jnt_type) or np.any(m.jnt_pos != 0.0):
        raise ValueError(f"the closed form needs {N} hinges with anchors at their bodies' origins")
    if [_owner(m, int(m.body_parentid[b])) for b in bodies] != [0, *bodies[:-1]]:
        raise ValueError("the closed form needs the jointed bodies in one chain")
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)  # q = 0: every joint rotation is the identity
    world_rot = [d.xmat[b].reshape(3, 3) for b in bodies]
    world_pos = [d.xpos[b] for b in bodies]
    rot, pos = np.zeros((N, 3, 3)), np.zeros((N, 3))
    previous_rot, previous_pos = np.eye(3), np.zeros(3)
    for k in range(N):
        rot[k] = previous_rot.T @ world_rot[k]
        pos[k] = previous_rot.T @ (world_pos[k] - previous_pos)
        previous_rot, previous_pos = world_rot[k], world_pos[k]
    mass, com, inertia = np.zeros(N), np.zeros((N, 3)), np.zeros((N, 3, 3))
    for k, owner in enumerate(bodies):
        parts = [b for b in range(1, m.nbody) if _owner(m, b) == owner]
        masses = np.array([m.body_mass[b] for b in parts])
        centres = np.array([world_rot[k].T @ (d.xipos[b] - world_pos[k]) for b in parts])
        mass[k] = masses.sum()
        com[k] = masses @ centres / mass[k]
        for b, mb, cb in zip(parts, masses, centres, strict=True):
            r = world_rot[k].T @ d.ximat[b].reshape(3, 3)
            offset = cb - com[k]
            inertia[k] += r @ np.diag(m.body_inertia[b]) @ r.T + mb * (
                offset @ offset * np.eye(3) - np.outer(offset, offset)
            )
    last = world_rot[-1].T @ (d.site_xpos[site] - world_pos[-1])
    if _owner(m, int(m.site_bodyid[site])) != bodies[-1]:
        raise ValueError("the closed form needs the TCP site on the last jointed body")
    return ClosedForm(
        np.array(m.jnt_axis, dtype=float),
        rot,
        pos,
        mass,
        com,
        inertia,
        np.array(m.dof_armature, dtype=float),
        np.array(m.opt.gravity, dtype=float),
        last,
        np.zeros((N, 3, 3)),
        np.zeros((N, 3)),
        np.zeros((N, 3)),
        np.zeros((N, 3)),
        np.zeros((N, 3, 3)),
    )


@njit(cache=True, inline="always")
def _cross(a: tuple, b: tuple) -> tuple:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, inline="always")
def _dot(a: tuple, b: tuple) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, inline="always")
def _sub(a: tuple, b: tuple) -> tuple:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True, inline="always")
def _add(a: tuple, b: tuple) -> tuple:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True, inline="always")
def _scale(s: float, a: tuple) -> tuple:
    return (s * a[0], s * a[1], s * a[2])


@njit(cache=True, inline="always")
def _row(a: np.ndarray, k: int) -> tuple:
    return (a[k, 0], a[k, 1], a[k, 2])


@njit(cache=True, inline="always")
def _times(a: np.ndarray, v: tuple) -> tuple:
    """The 3x3 matrix `a` times v."""
    return (
        a[0, 0] * v[0] + a[0, 1] * v[1] + a[0, 2] * v[2],
        a[1, 0] * v[0] + a[1, 1] * v[1] + a[1, 2] * v[2],
        a[2, 0] * v[0] + a[2, 1] * v[1] + a[2, 2] * v[2],
    )


@njit(cache=True)
def closed_form_update(
    cf: ClosedForm, q: np.ndarray, M: np.ndarray, G: np.ndarray, tcp: np.ndarray, jac: np.ndarray
) -> None:
    """M(q) (armature included), G(q), the TCP and its translational Jacobian, unscaled;
    keeps the world-frame kinematics for `closed_form_velocity_product`."""
    for k in range(N):
        a = _row(cf.axis, k)
        s, c1 = np.sin(q[k]), 1.0 - np.cos(q[k])
        # pre = R_k-1 rot_k (the body's frame before its joint turns), R_k = pre Rot(a, q_k)
        # with Rot by Rodrigues' formula: I + s [a]x + (1 - cos) ([a]x)^2
        for i in range(3):
            if k == 0:
                pre = (cf.rot[k, i, 0], cf.rot[k, i, 1], cf.rot[k, i, 2])
                cf.anchor[k, i] = cf.pos[k, i]
            else:
                parent = cf.frame[k - 1]
                pre = (
                    parent[i, 0] * cf.rot[k, 0, 0] + parent[i, 1] * cf.rot[k, 1, 0] + parent[i, 2] * cf.rot[k, 2, 0],
                    parent[i, 0] * cf.rot[k, 0, 1] + parent[i, 1] * cf.rot[k, 1, 1] + parent[i, 2] * cf.rot[k, 2, 1],
                    parent[i, 0] * cf.rot[k, 0, 2] + parent[i, 1] * cf.rot[k, 1, 2] + parent[i, 2] * cf.rot[k, 2, 2],
                )
                cf.anchor[k, i] = cf.anchor[k - 1, i] + _dot(
                    (parent[i, 0], parent[i, 1], parent[i, 2]), _row(cf.pos, k)
                )
            along = _dot(pre, a)
            cf.z[k, i] = along
            side = _cross(pre, a)  # row i of pre [a]x
            for j in range(3):
                cf.frame[k, i, j] = pre[j] + s * side[j] + c1 * (a[j] * along - pre[j])
        frame = cf.frame[k]
        centre = _times(frame, _row(cf.com, k))
        for i in range(3):
            cf.c[k, i] = cf.anchor[k, i] + centre[i]
        # I_k = R_k I R_k^T
        for j in range(3):
            column = _times(cf.inertia[k], (frame[j, 0], frame[j, 1], frame[j, 2]))
            for i in range(j, 3):
                value = _dot((frame[i, 0], frame[i, 1], frame[i, 2]), column)
                cf.inertia_w[k, i, j] = value
                cf.inertia_w[k, j, i] = value
    last = cf.frame[N - 1]
    end = _add(_row(cf.anchor, N - 1), _times(last, (cf.tcp[0], cf.tcp[1], cf.tcp[2])))
    for i in range(3):
        tcp[i] = end[i]
    g = (cf.gravity[0], cf.gravity[1], cf.gravity[2])
    for j in range(N):
        zj, pj = _row(cf.z, j), _row(cf.anchor, j)
        lever = _cross(zj, _sub(end, pj))
        for u in range(3):
            jac[u, j] = lever[u]
        # G_j = -z_j . sum_k>=j (c_k - p_j) x m_k g
        moment = (0.0, 0.0, 0.0)
        for k in range(j, N):
            moment = _add(moment, _scale(cf.mass[k], _cross(_sub(_row(cf.c, k), pj), g)))
        G[j] = -_dot(zj, moment)
    for i in range(N):
        zi, pi = _row(cf.z, i), _row(cf.anchor, i)
        for j in range(i, N):
            zj, pj = _row(cf.z, j), _row(cf.anchor, j)
            total = cf.armature[i] if i == j else 0.0
            for k in range(j, N):
                ck = _row(cf.c, k)
                arm_i = _cross(zi, _sub(ck, pi))
                arm_j = _cross(zj, _sub(ck, pj))
                total += cf.mass[k] * _dot(arm_i, arm_j) + _dot(zi, _times(cf.inertia_w[k], zj))
            M[i, j] = total
            M[j, i] = total


@njit(cache=True)
def closed_form_velocity_product(cf: ClosedForm, x: np.ndarray, out: np.ndarray) -> None:
    """h(x) = C(q, x) x at the q of the last `closed_form_update`, into `out`."""
    zero = (0.0, 0.0, 0.0)
    w = zero  # angular velocity of body k
    alpha = zero  # its angular acceleration at zero joint acceleration
    # Per body: the force m_k a_k on its centre and the torque I_k alpha_k + w_k x I_k w_k
    # about it; then h_j = z_j . sum_k>=j [(c_k - p_j) x force_k + torque_k].
    f0 = f1 = f2 = t0 = t1 = t2 = zero
    vel0 = vel1 = vel2 = zero  # anchor velocities
    zd0 = zd1 = zd2 = zero  # z_j'
    for k in range(N):
        zk, pk, ck = _row(cf.z, k), _row(cf.anchor, k), _row(cf.c, k)
        if k == 0:
            vel = zero
            zdot = zero
        else:
            vel = _add(vel1 if k == 2 else vel0, _cross(w, _sub(pk, _row(cf.anchor, k - 1))))
            zdot = _cross(w, zk)
        if k == 1:
            vel1, zd1 = vel, zdot
        elif k == 2:
            vel2, zd2 = vel, zdot
        w = _add(w, _scale(x[k], zk))
        alpha = _add(alpha, _scale(x[k], zdot))
        # a_c = sum_j<=k x_j [z_j' x (c_k - p_j) + z_j x (v_c - v_p_j)], v_c = v_p_k + w_k x (c_k - p_k)
        cv = _add(vel, _cross(w, _sub(ck, pk)))
        acc = zero
        for j in range(k + 1):
            pj = _row(cf.anchor, j)
            zdj = zd0 if j == 0 else (zd1 if j == 1 else zd2)
            vj = vel0 if j == 0 else (vel1 if j == 1 else vel2)
            term = _add(_cross(zdj, _sub(ck, pj)), _cross(_row(cf.z, j), _sub(cv, vj)))
            acc = _add(acc, _scale(x[j], term))
        force = _scale(cf.mass[k], acc)
        torque = _add(_times(cf.inertia_w[k], alpha), _cross(w, _times(cf.inertia_w[k], w)))
        if k == 0:
            f0, t0 = force, torque
        elif k == 1:
            f1, t1 = force, torque
        else:
            f2, t2 = force, torque
    for j in range(N):
        pj = _row(cf.anchor, j)
        total = zero
        for k in range(j, N):
            fk = f0 if k == 0 else (f1 if k == 1 else f2)
            tk = t0 if k == 0 else (t1 if k == 1 else t2)
            total = _add(total, _add(_cross(_sub(_row(cf.c, k), pj), fk), tk))
        out[j] = _dot(_row(cf.z, j), total)
