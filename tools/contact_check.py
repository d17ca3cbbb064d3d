"""The measured force against the wall's own spring force, per side, controller and d_scale.

    python tools/contact_check.py [DURATION] [D_SCALES] [CONTROLLERS] [SIDES]
    python tools/contact_check.py 5 0,0.01,0.1,0.5,1 pd,arhfpc,smc,backstepping above,below

After the transient (2 s): RMS(force - k_e * deflection), the ticks that read 0 N while
k_e * deflection exceeds 5 N, and the plate's inertial force (its mass times the second
difference of the recorded deflection) while pressed. tests/plant/test_contact.py checks the same.
"""

from __future__ import annotations

import sys

import numpy as np

import puma_contact


def main(argv: list[str]) -> None:
    duration = float(argv[0]) if argv else 5.0
    scales = [float(x) for x in argv[1].split(",")] if len(argv) > 1 else [0.0, 0.01, 0.1, 0.5, 1.0]
    controllers = argv[2].split(",") if len(argv) > 2 else ["pd", "arhfpc", "smc", "backstepping"]
    sides = argv[3].split(",") if len(argv) > 3 else ["above", "below"]
    for side in sides:
        for controller in controllers:
            for d_scale in scales:
                r = puma_contact.run({"wall.side": side}, controller=controller, duration=duration, d_scale=d_scale)
                a, m = r.arrays(), r.metrics
                late = a["t"] >= 2.0
                zero = int(np.sum((a["force"][late] <= 0.0) & (a["force_model"][late] > 5.0)))
                print(
                    f"{side:5s} {controller:12s} d_scale {d_scale:<5g} {r.status:9s} "
                    f"RMS(force - k_e delta) {m['sensor_model_rms']:7.3f} N, "
                    f"plate inertia {m['plate_inertia_rms']:7.3f} N, "
                    f"0 N while pressed: {zero} of {int(late.sum())} ticks"
                )


if __name__ == "__main__":
    main(sys.argv[1:])
