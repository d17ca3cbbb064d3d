"""A free-floating probe pushed with 10 N into a wall of k = 500 N/m (docs/compliant-contact.md).

python examples/compliant_wall.py
"""

import mujoco

from puma_contact.plant.walls import compliant_wall

K, PUSH = 500.0, 10.0  # N/m, N
# A wall whose face, at x = 0.5 m, looks along -x; the probe sphere is the geom that touches it.
wall = compliant_wall(K, damping_ratio=1.0, normal=(-1, 0, 0), at=(0.5, 0, 1), probe_geom="probe")
scene = """<mujoco>
  <option timestep="0.001" gravity="0 0 0"/>
  <worldbody>
    <body name="probe" pos="0.45 0 1"><freejoint/><geom name="probe" type="sphere" size="0.02" mass="0.5"/></body>
  </worldbody>
  <include file="wall.xml"/>
</mujoco>"""
m = mujoco.MjModel.from_xml_string(scene, {"wall.xml": wall.encode()})
d = mujoco.MjData(m)
d.xfrc_applied[m.body("probe").id, 0] = PUSH  # along +x, into the wall
mujoco.mj_step(m, d, nstep=3000)
deflection = d.joint("wall_z").qpos[0]  # m, how far the plate is pushed in
found, force = d.sensor("wall_contacts").data[:2]  # the first contact: found, normal force (N)
tip = d.geom("probe").xpos[0] + m.geom("probe").size[0]
print(f"deflection {deflection * 1e3:.4f} mm, k * deflection {K * deflection:.5f} N, sensor {force:.5f} N")
print(f"probe tip {(tip - 0.5 - deflection) * 1e6:.1f} um inside the plate's face")
