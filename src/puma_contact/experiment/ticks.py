"""The compiled control tick (EXPERIMENT.md section 4): `run_ticks` runs a chunk of ticks and
their physics steps without returning to Python, and `write_row`, the record row's one
writer, is called by it and by the Python path (experiment/loop.py `Experiment._on_control`).

The tick runs between MuJoCo's `mj_step1` and `mj_step2`, where MuJoCo calls its control
callback. `run_ticks` names `controller_compute`, `controller_advance` and
`controller_internals` as globals of this module, which experiment/plugin_loop.py swaps for
a compiled plugin's functions.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from puma_contact.control.compiled import controller_advance, controller_compute, controller_internals
from puma_contact.control.parts.linalg import all_finite, put
from puma_contact.control.parts.saturation import saturate, scale_to_limits
from puma_contact.control.state import ControllerParams, ControllerState
from puma_contact.experiment.faults import NO_FAULT, NON_FINITE, FaultChecks, check_faults
from puma_contact.plant.plant import (
    FORCE,
    TIME,
    PlantArrays,
    after_step,
    apply_disturbances,
    apply_slip,
    apply_wall,
    model_force,
    motor_velocity,
    wall_deflection,
)
from puma_contact.robot.mjc import MjFunctions, ccall
from puma_contact.robot.model import N_JOINTS, NominalArrays

CLOCK_MISMATCH = -1  # run_ticks: the plant's clock is not the reference's (a bug, never a result)

T = TypeVar("T")


@njit(cache=True, inline="always")
def write_row(
    row: np.ndarray,
    c: Any,
    t: float,
    q: np.ndarray,
    qd: np.ndarray,
    q_d: np.ndarray,
    qd_d: np.ndarray,
    qdd_d: np.ndarray,
    tau_cmd: np.ndarray,
    tau: np.ndarray,
    force: float,
    force_model: float,
    force_d: float,
    deflection: float,
    tcp: np.ndarray,
    tcp_d: np.ndarray,
    truth: np.ndarray,
    at_limit: int,
) -> None:
    """One tick's BASE_GROUPS into `row` at the columns `c` (signals.columns; the internals
    are the controller's to write): the one writer of both paths of the loop."""
    row[c.t] = t
    put(row, c.q, q)
    put(row, c.qd, qd)
    put(row, c.q_d, q_d)
    put(row, c.qd_d, qd_d)
    put(row, c.qdd_d, qdd_d)
    put(row, c.tau_cmd, tau_cmd)
    put(row, c.tau, tau)
    row[c.force] = force
    row[c.force_model] = force_model
    row[c.force_d] = force_d
    row[c.deflection] = deflection
    put(row, c.tcp, tcp)
    put(row, c.tcp_d, tcp_d)
    put(row, c.d, truth[0:3])  # the plant's truth: d, tau_d, friction
    put(row, c.tau_d, truth[3:6])
    put(row, c.friction, truth[6:9])
    row[c.at_limit] = at_limit


@njit(cache=True, inline="always")
def joints_at_limit(fc: FaultChecks) -> int:
    """How many of joints 1-3 are at or beyond an end of their range (0 without stops)."""
    if not fc.joint_limits:
        return 0
    count = 0
    for j in range(N_JOINTS):
        if fc.qpos[j] <= fc.q_range[j, 0] or fc.qpos[j] >= fc.q_range[j, 1]:
            count += 1
    return count


@intrinsic
def _borrowed(typingctx, value):
    """The same array, or tuple (of tuples) of arrays and numbers, without numba's reference counting.

    Every view, and every inlined call that takes a tuple of arrays, increfs and decrefs each
    array atomically: run_ticks had 536 incref sites, and perf put the two atomic
    instructions at 11-15 % of a run's samples. run_ticks's caller holds the arrays for the
    whole call, so inside it they can be borrowed: with a null meminfo, numba's incref and
    decref of them do nothing (86 incref sites are left, for the loop's own arrays).
    """

    def strip(context, builder, ty, member):
        if isinstance(ty, types.BaseTuple):  # a tuple in the tuple: a compiled plugin's state
            return strip_members(context, builder, ty, member)
        if isinstance(ty, types.Array):
            array = context.make_array(ty)(context, builder, value=member)
            array.meminfo = cgutils.get_null_value(array.meminfo.type)
            array.parent = cgutils.get_null_value(array.parent.type)
            return array._getvalue()
        context.nrt.incref(builder, ty, member)  # anything else stays owned as usual
        return member

    def strip_members(context, builder, ty, arg):
        out = arg
        for i, member_ty in enumerate(cast(Any, ty)):  # a numba tuple type iterates over its members
            out = builder.insert_value(out, strip(context, builder, member_ty, builder.extract_value(arg, i)), i)
        return out

    def codegen(context, builder, signature, args):
        (arg,) = args
        return strip(context, builder, signature.args[0], arg)

    return value(value), codegen


# The intrinsic as run_ticks calls it: borrowed(array or tuple) -> the same, not counted.
borrowed = cast(Callable[[T], T], _borrowed)


@njit(cache=True, nogil=True)  # the sinks' thread works while it runs
def run_ticks(
    fns: MjFunctions,
    pl: PlantArrays,
    nom: NominalArrays,
    par: ControllerParams,
    st: ControllerState,
    fc: FaultChecks,
    ref_t: np.ndarray,
    ref_q: np.ndarray,
    ref_qd: np.ndarray,
    ref_qdd: np.ndarray,
    ref_tcp: np.ndarray,
    ref_force: np.ndarray,
    rows: np.ndarray,
    row0: int,
    limit: np.ndarray,
    scaled: bool,
    substeps: int,
    cols: Any,  # the recording.signals.Columns of the run's layout
) -> tuple[int, int, int, float]:
    """Run len(ref_t) control ticks (and their physics steps), writing rows from `row0`.

    Returns (ticks completed, fault code, fault index, fault value). A tick that faults is
    not completed: its row is not counted and its physics step is not finished.
    """
    n = ref_t.size
    pl, nom, par, st, fc = borrowed(pl), borrowed(nom), borrowed(par), borrowed(st), borrowed(fc)
    ref_q, ref_qd, ref_qdd, ref_tcp = borrowed(ref_q), borrowed(ref_qd), borrowed(ref_qdd), borrowed(ref_tcp)
    rows = borrowed(rows)
    tau_cmd, tau, qd = np.empty(N_JOINTS), np.empty(N_JOINTS), np.empty(N_JOINTS)
    q = pl.qpos[:N_JOINTS]  # a view: the positions do not change between mj_step1 and mj_step2
    for i in range(n):
        for k in range(substeps):
            apply_disturbances(pl)
            ccall(fns.step1, (pl.m, pl.d))
            if k == 0:
                t = pl.scalars[TIME]
                if t != ref_t[i]:
                    return i, CLOCK_MISMATCH, 0, t
                force = pl.scalars[FORCE]
                motor_velocity(pl, qd)
                controller_compute(
                    fns, nom, par, st, q, qd, force, ref_q[i], ref_qd[i], ref_qdd[i], ref_tcp[i], ref_force[i], tau_cmd
                )
                if scaled:
                    scale_to_limits(tau_cmd, limit, tau)
                else:
                    saturate(tau_cmd, limit, tau)
                pl.ctrl[:N_JOINTS] = tau
                controller_advance(fns, nom, par, st, tau)
                row = rows[row0 + i]
                write_row(
                    row,
                    cols,
                    t,
                    q,
                    qd,
                    ref_q[i],
                    ref_qd[i],
                    ref_qdd[i],
                    tau_cmd,
                    tau,
                    force,
                    model_force(pl),
                    ref_force[i],
                    wall_deflection(pl),
                    pl.site_xpos[pl.tcp_site],
                    ref_tcp[i],
                    pl.truth,
                    joints_at_limit(fc),
                )
                controller_internals(par, st, row[cols.internals :])
                if not all_finite(row):
                    return i, NON_FINITE, 0, 0.0
                code, index, value = check_faults(fc, t, force)
                if code != NO_FAULT:
                    return i, code, index, value
            apply_slip(fns, pl)
            apply_wall(pl)
            ccall(fns.step2, (pl.m, pl.d))
            after_step(pl)
    return n, NO_FAULT, 0, 0.0


def compiled_loop_is_cached(ticks: Any = run_ticks) -> bool:
    """Whether numba's on-disk cache holds the compiled loop (it compiles once per install)."""
    return Path(ticks._cache._cache_file._index_path).exists()  # numba's


def compile_notice(ticks: Any = run_ticks) -> bool:
    """Say so before the one-time compilation, which takes tens of seconds; True if it is due."""
    if compiled_loop_is_cached(ticks):
        return False
    print(
        "puma-contact: compiling the control loop for this installation (once, about 20-60 s) ...",
        file=sys.stderr,
        flush=True,
    )
    return True
