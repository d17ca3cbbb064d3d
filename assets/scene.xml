<!--
  The experiment scene: the PUMA 560 and a compliant Z-plane at z = x_e, realised as a
  spring-mounted plate (docs/experiment.md, Wall). MuJoCo's soft-contact
  stiffness is an acceleration per metre, not N/m, so the compliance is the plate's slide
  spring (k_e, N/m) and the probe-plate contact itself is stiff.
  The plant overrides x_e (body pos; the plate lies below x_e for a table), k_e (joint
  stiffness), the plate damping (wall.damping_ratio, none by default) and the contact friction.
  The plate body, its contact pair and the sensor are the lines of
  puma_contact.plant.walls.compliant_wall(100, damping_ratio=0, travel=0.5, at=1.0, size=(1.5, 1.5, 0.005),
  name="plate", probe_geom="probe_tip") (tests/plant/test_walls.py keeps them so).
-->
<mujoco model="puma560_wall">
  <include file="puma560.xml"/>

  <option timestep="0.001" gravity="0 0 -9.81" integrator="implicitfast"/>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="2 2 0.01" contype="0" conaffinity="0" rgba="0.3 0.3 0.3 1"/>
    <!-- Lower face at the body origin, resting at z = x_e; pushed up it deflects (slide >= 0). -->
    <body name="plate" pos="0 0 1" zaxis="0 0 1" gravcomp="1">
      <joint name="plate_z" type="slide" axis="0 0 1" stiffness="100" springref="0" damping="0" range="0 0.5" limited="true" solreflimit="0.004 1"/>
      <inertial pos="0 0 0.005" mass="0.2" diaginertia="0.15000166666666667 0.15000166666666667 0.3"/>
      <geom name="plate" type="box" pos="0 0 0.005" size="1.5 1.5 0.005" contype="0" conaffinity="0" rgba="0.2 0.5 0.9 0.4"/>
    </body>
  </worldbody>

  <!-- The only contact in the scene: probe tip against the plate, frictionless by default. -->
  <contact>
    <pair name="probe_plate" geom1="probe_tip" geom2="plate" condim="1" solref="0.004 1"/>
  </contact>

  <!-- The force sensor: per probe-plate contact (up to 4), found count and force in the contact
       frame (normal first), evaluated after the constraint solve of each step. -->
  <sensor>
    <contact name="plate_contacts" geom1="probe_tip" geom2="plate" num="4" data="found force" reduce="none"/>
  </sensor>
</mujoco>
