"""Why the projected hybrid form fails in the paper's own simulation (docs/paper-deviations.md).

    python tools/projected_paper_sim.py

Prints, along the joint path (64) of `--config paper_sim`, the conditioning of the
translational TCP Jacobian J(q_d) that the projection P = J^-1 S1 J inverts, and for each
controller with `hybrid = projected` when its commanded torque first exceeds 1000 N m and
the conditioning of J at the measured q there.
"""

from __future__ import annotations

import numpy as np

from puma_contact.experiment.loop import Experiment
from puma_contact.robot.nominal import NominalModel
from puma_contact.settings import resolve
from puma_contact.tasks.tasks import make_task

S1 = np.diag([1.0, 1.0, 0.0])


def main() -> None:
    base = resolve(config="paper_sim", overrides={"hybrid": "projected", "d_scale": 0.0})
    task, nominal = make_task(base), NominalModel(motor_inertia=False)
    times = np.arange(0.0, base["duration"], 0.01)
    cond, norm = [], []
    for t in times:
        ref = task.reference(float(t))
        nominal.update(ref.q, ref.qd)
        cond.append(np.linalg.cond(nominal.jac))
        norm.append(np.linalg.norm(np.linalg.solve(nominal.jac, S1 @ nominal.jac), 2))
    cond_a, norm_a = np.array(cond), np.array(norm)
    print(
        f"J(q_d) along (64), {base['duration']:g} s: condition number median {np.median(cond_a):.1f}, "
        f"max {cond_a.max():.0f} at t = {times[cond_a.argmax()]:.2f} s, "
        f"above 50 for {np.mean(cond_a > 50) * 100:.1f} % of the path; |P| = |J^-1 S1 J| max {norm_a.max():.0f}"
    )
    for d_scale in (0.0, 1.0):
        for controller in ("arhfpc", "pd", "smc", "backstepping"):
            chosen = {"hybrid": "projected", "controller": controller, "d_scale": d_scale}
            s = resolve(config="paper_sim", overrides=chosen)
            r = Experiment(s).simulate()
            a = r.arrays()
            big = np.flatnonzero(np.abs(a["tau_cmd"]).max(axis=1) > 1000.0)
            where = ""
            if len(big):
                nominal.update(a["q"][big[0]], a["qd"][big[0]])
                cond_q = np.linalg.cond(nominal.jac)
                where = f", first |tau_cmd| > 1000 N m at t = {a['t'][big[0]]:.3f} s (cond J(q) there {cond_q:.1f})"
            m = r.metrics
            print(
                f"d_scale {d_scale:g} {controller:12s}: "
                f"RMS e {m['rms_e1']:.2f} {m['rms_e2']:.2f} {m['rms_e3']:.2f} rad, "
                f"force RMS error {m['force_rms']:.1f} N, saturated {100 * m['saturation_share']:.0f} %, "
                f"max |tau_cmd| {max(m['max_tau1'], m['max_tau2'], m['max_tau3']):.3g} N m{where}"
            )


if __name__ == "__main__":
    main()
