"""docs/figures/compliant_contact.png: the contact force against the plate's deflection for
three stiffnesses of `puma_contact.plant.walls.compliant_wall`, with the line k * deflection.

python tools/compliant_contact_figure.py [OUT.png]

A 0.5 kg free-floating probe (no gravity) is pushed into each wall with 2, 4, ..., 20 N and
left 2 s to come to rest; each point is the contact sensor's force against the plate's
joint position at the end.
"""

from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import mujoco
import numpy as np

from puma_contact.plant.walls import compliant_wall

SCENE = """<mujoco>
  <option timestep="0.001" gravity="0 0 0"/>
  <worldbody>
    <body name="probe" pos="0 0 0.95"><freejoint/><geom name="probe" type="sphere" size="0.02" mass="0.5"/></body>
  </worldbody>
  <include file="wall.xml"/>
</mujoco>"""
STIFFNESSES = (100.0, 300.0, 1000.0)  # N/m
PUSHES = np.arange(2.0, 21.0, 2.0)  # N


def at_rest(k: float, push: float) -> tuple[float, float]:
    """(deflection m, sensor force N) with the probe pushed up into a ceiling at z = 1 m."""
    wall = compliant_wall(k, damping_ratio=1.0, at=1.0, probe_geom="probe")
    m = mujoco.MjModel.from_xml_string(SCENE, {"wall.xml": wall.encode()})
    d = mujoco.MjData(m)
    d.xfrc_applied[m.body("probe").id, 2] = push
    mujoco.mj_step(m, d, nstep=2000)
    return float(d.joint("wall_z").qpos[0]), float(d.sensor("wall_contacts").data[1])


def main(out: str) -> None:
    fig, ax = plt.subplots(figsize=(8.5, 4))
    for k, colour in zip(STIFFNESSES, ("C0", "C1", "C2"), strict=True):
        points = np.array([at_rest(k, push) for push in PUSHES])
        worst = np.max(np.abs(points[:, 1] - k * points[:, 0]) / points[:, 1])
        print(f"k = {k:g} N/m: largest |force - k * deflection| / force = {worst:.1e}")
        line = np.linspace(0.0, points[:, 0].max() * 1.05, 2)
        ax.plot(line * 1e3, k * line, "--", color=colour, lw=1, label=f"k δ, k = {k:g} N/m")
        ax.plot(points[:, 0] * 1e3, points[:, 1], "o", color=colour, ms=4, label=f"contact sensor, k = {k:g} N/m")
    ax.set_xlabel("plate deflection δ [mm]")
    ax.set_ylabel("contact force [N]")
    ax.set_title("compliant_wall: contact force at rest against deflection")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0))  # beside the data, not on it
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/figures/compliant_contact.png")
