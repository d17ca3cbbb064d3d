"""Your own controller, compiled: the gravity-compensated PD of my_controller.py, run inside
the compiled loop like a built-in instead of on the Python path.

    tau = -kp x1~ - kd x1~' + G^(q) + J^T S2 lambda_c

The same law and the same recorded internals as my_controller.GravityPD, written as numba
functions over named tuples (control/plugin_compiled.py says what a compiled plugin
declares). It reuses the built-in PD's parameters (`--set pd.kp=...`) and the shared parts
of control/compiled.py: `hybrid_begin` (nominal model, x1~ (14), x1~', the PI force loop
(41)), `hybrid_sum` (46), and the shared states' step and internals (`shared_advance`,
`shared_internals`). Those, not `controller_advance` and `controller_internals`, which
dispatch to every built-in kind: the loop would compile every kind's step too. Use it like
the Python one: `pip install ./examples`, then
    puma-contact run --controller gravity_pd_compiled --set d_scale=0
or from Python: `python examples/my_compiled_controller.py`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from puma_contact.control import pd
from puma_contact.control.compiled import hybrid_begin, hybrid_sum, shared_advance
from puma_contact.control.parts.hybrid import shared_internals
from puma_contact.control.parts.linalg import put
from puma_contact.control.plugin_compiled import CompiledPlugin
from puma_contact.control.state import (
    SHARED_INTERNALS,
    ControllerParams,
    ControllerState,
    controller_params,
    internal_offsets,
    new_state,
    reset_state,
)
from puma_contact.interfaces import ControllerKind

INTERNALS = SHARED_INTERNALS + (("gravity", 3),)  # recorded every tick, in this order
AT = internal_offsets(INTERNALS)  # AT.gravity: where the gravity term starts in the row


class GravityState(NamedTuple):
    base: ControllerState  # the shared parts' states (x1~, x1~', the force loop)
    gravity: np.ndarray  # G^(q) of this tick


@njit(cache=True, inline="always")  # inlined into the loop, as the built-ins are
def compute(fns, nom, par, st, q, qd, force, q_d, qd_d, qdd_d, tcp_d, force_d, out):  # type: ignore[no-untyped-def]
    b = st.base
    hybrid_begin(fns, nom, par, b, q, qd, force, q_d, qd_d, tcp_d, force_d)  # updates nom at q
    for i in range(3):
        st.gravity[i] = nom.G[i]
        b.tau_cmd[i] = -par.pd_kp * b.x1_err[i] - par.pd_kd * b.x1_err_rate[i] + st.gravity[i]
    return hybrid_sum(b, out)


@njit(cache=True, inline="always")  # inlined into the loop, as the built-ins are
def advance(fns, nom, par, st, applied):  # type: ignore[no-untyped-def]
    shared_advance(par, st.base, applied)  # the force loop's integral, as PD's


@njit(cache=True, inline="always")  # inlined into the loop, as the built-ins are
def internals(par, st, out):  # type: ignore[no-untyped-def]
    shared_internals(st.base, out)  # SHARED_INTERNALS, as PD's
    put(out, AT.gravity, st.gravity)


class GravityPDCompiled(CompiledPlugin):
    name = "gravity_pd_compiled"
    internal_groups = INTERNALS
    compute_fn, advance_fn, internals_fn = compute, advance, internals

    @staticmethod
    def make_params(config) -> ControllerParams:  # type: ignore[no-untyped-def]
        return controller_params(config, ControllerKind.pd, pd.params(config))

    @staticmethod
    def make_state(params: ControllerParams) -> GravityState:
        return GravityState(new_state(params), np.zeros(3))

    @staticmethod
    def reset_state(st: GravityState, par: ControllerParams) -> None:
        reset_state(st.base, par)
        st.gravity[:] = 0.0


if __name__ == "__main__":
    from my_controller import GravityPD

    import puma_contact

    for cls in (GravityPD, GravityPDCompiled):
        result = puma_contact.run(controller=cls, d_scale=0.0, duration=5.0)
        print(
            f"{result.settings['controller']:20s} force RMS error {result.metrics['force_rms']:.2f} N, "
            f"I_RSE {result.metrics['i_rse']:.3f}, {result.wall_time:.2f} s wall"
        )
