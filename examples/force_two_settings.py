"""Two settings of one experiment, and the contact force of both in one figure.

python examples/force_two_settings.py [DURATION_S] [OUT.png]
"""

from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import puma_contact

duration = float(sys.argv[1]) if len(sys.argv) > 1 else 10.0
out = sys.argv[2] if len(sys.argv) > 2 else "force_two_settings.png"

fig, ax = plt.subplots(figsize=(8, 3.5))
for k_e in (100.0, 300.0):  # wall stiffness, N/m
    result = puma_contact.run({"wall.k_e": k_e}, d_scale=0.0, preset="contact", duration=duration)
    a = result.arrays()  # one row per 1 ms control tick
    ax.plot(
        a["t"],
        a["force"],
        lw=0.8,
        label=f"k_e = {k_e:g} N/m: {result.status}, force RMS error {result.metrics['force_rms']:.2f} N",
    )
ax.plot(a["t"], a["force_d"], "k--", lw=0.8, label="desired")
ax.set_xlabel("time [s]")
ax.set_ylabel("contact force [N]")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(out, dpi=110)
print(f"wrote {out}")
