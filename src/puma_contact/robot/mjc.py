"""MuJoCo's C functions, called from numba-compiled code.

The compiled loop (loop.py) steps the plant and evaluates the nominal model without going
back to Python: it calls `mj_step1`, `mj_step2`, `mj_kinematics`, ... of the libmujoco that
the `mujoco` package loads, through their addresses. The addresses are passed in at run
time (an `MjFunctions` tuple), never baked into the compiled code, so numba can cache it on
disk. Pointers to MjModel/MjData are their `_address`; pointers to arrays are
`array.ctypes.data`.
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple, cast

import mujoco
from llvmlite import ir
from numba import types
from numba.extending import intrinsic


def _library() -> ctypes.CDLL:
    # The shared library the Python bindings themselves use (same process, same copy).
    folder = Path(mujoco.__file__).parent
    matches = sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib"))
    if not matches:
        raise ImportError(f"libmujoco not found in {folder}")
    return ctypes.CDLL(str(matches[0]))


class MjFunctions(NamedTuple):
    """Addresses of the MuJoCo C functions the compiled loop calls."""

    step1: int  # mj_step1(m, d): position and velocity stages, then the control callback point
    step2: int  # mj_step2(m, d): actuation, acceleration, constraints, integration
    kinematics: int  # mj_kinematics(m, d)
    com_pos: int  # mj_comPos(m, d)
    crb: int  # mj_crb(m, d)
    full_m: int  # mj_fullM(m, d, dst)
    com_vel: int  # mj_comVel(m, d)
    rne: int  # mj_rne(m, d, flg_acc, result)
    jac_site: int  # mj_jacSite(m, d, jacp, jacr, site)
    contact_force: int  # mj_contactForce(m, d, id, result)
    mul_m: int  # mj_mulM(m, d, res, vec)


@functools.cache  # one library per process
def mj_functions() -> MjFunctions:
    lib = _library()
    names = (
        "mj_step1",
        "mj_step2",
        "mj_kinematics",
        "mj_comPos",
        "mj_crb",
        "mj_fullM",
        "mj_comVel",
        "mj_rne",
        "mj_jacSite",
        "mj_contactForce",
        "mj_mulM",
    )
    return MjFunctions(*(int(ctypes.cast(getattr(lib, n), ctypes.c_void_p).value or 0) for n in names))


def _ir_type(t: types.Type) -> ir.Type:
    return ir.IntType(32) if t == types.int32 else ir.IntType(64)


@intrinsic
def _ccall(typingctx, fn, args):
    """Call the void C function at address `fn` with a tuple of integer arguments.

    int64/uint64 arguments pass as 64-bit integers (pointers on the x86-64 and arm64 ABIs),
    int32 arguments as C ints.
    """
    sig = types.void(fn, args)

    def codegen(context, builder, signature, llargs):
        fnptr, tup = llargs
        arg_types = signature.args[1].types
        values = [builder.extract_value(tup, i) for i in range(len(arg_types))]
        fnty = ir.FunctionType(ir.VoidType(), [_ir_type(t) for t in arg_types])
        builder.call(builder.inttoptr(fnptr, fnty.as_pointer()), values)
        return context.get_dummy_value()

    return sig, codegen


# The intrinsic as the compiled code calls it: ccall(function address, (argument, ...)).
ccall = cast(Callable[[int, tuple], None], _ccall)
