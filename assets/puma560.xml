<!--
  Unimation PUMA 560, joints 1-3 actuated, joints 4-6 locked at 0.

  Sources: standard-DH kinematics and dynamic parameters from Corke and Armstrong-Helouvry,
  "A search for consensus among model parameters reported for the PUMA 560" (ICRA 1994),
  as tabulated in docs/experiment.md, Model (SI units, COM in the DH link
  frame, inertia about the COM). Derivation: the body of link i carries DH frame i-1 turned
  by joint i about its z axis; link i's inertial is placed at (a_i, 0, d_i) + Rx(alpha_i) r_i
  with orientation Rx(alpha_i); the next body sits at (a_i, 0, d_i) turned by Rx(alpha_i).

  Two inertia fixes (MuJoCo rejects a diagonal inertia with A + B < C):
  - link 1: (0, 0.35, 0) -> (0.175, 0.35, 0.175). Link 1 only turns about its own y axis
    (the joint 1 axis), so M(q) is unchanged.
  - link 3: Izz 0.0125 -> 0.020. This changes M(q) by at most about 0.0075 kg m^2.
  Link 1 has no mass in the source; it gets 1e-6 kg on the joint axis (no effect on M or G).
  Reflected motor inertia Jm G^2 is the joint armature (joints 1-3).
  No joint friction or damping here: the plant applies the paper's friction (2).
-->
<mujoco model="puma560">
  <compiler angle="degree" inertiafromgeom="false" autolimits="true"/>

  <default>
    <default class="puma">
      <joint type="hinge" axis="0 0 1" limited="true"/>
      <motor gear="1" ctrllimited="true"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" rgba="0.75 0.75 0.78 1"/>
      </default>
      <default class="probe">
        <geom contype="0" conaffinity="0" group="3" rgba="0.9 0.4 0.1 1"/>
      </default>
      <!-- Per-joint classes: armature Jm*G^2, limits from Corke's model, torque limits (9). -->
      <default class="joint1">
        <joint armature="0.784030" range="-160 160"/>
        <motor ctrlrange="-50 50"/>
      </default>
      <default class="joint2">
        <joint armature="2.324815" range="-45 225"/>
        <motor ctrlrange="-50 50"/>
      </default>
      <default class="joint3">
        <joint armature="0.576873" range="-225 45"/>
        <motor ctrlrange="-30 30"/>
      </default>
    </default>
  </default>

  <worldbody>
    <geom name="pedestal" class="visual" type="cylinder" fromto="0 0 0 0 0 0.55" size="0.08"/>
    <body name="link1" childclass="puma">
      <joint name="joint1" class="joint1"/>
      <inertial pos="0 0 0.67183" axisangle="1 0 0 90" mass="1e-6" diaginertia="0.175 0.35 0.175"/>
      <geom class="visual" type="cylinder" fromto="0 0 0.55 0 0 0.67183" size="0.09"/>
      <body name="link2" pos="0 0 0.67183" axisangle="1 0 0 90">
        <joint name="joint2" class="joint2"/>
        <inertial pos="0.068 0.006 0.2275" mass="17.4" diaginertia="0.13 0.524 0.539"/>
        <geom class="visual" type="capsule" fromto="0 0 0 0.4318 0 0" size="0.07"/>
        <geom class="visual" type="cylinder" fromto="0 0 -0.05 0 0 0.2" size="0.09"/>
        <body name="link3" pos="0.4318 0 0">
          <joint name="joint3" class="joint3"/>
          <inertial pos="0 0.07 0.16415" axisangle="1 0 0 -90" mass="4.8" diaginertia="0.066 0.086 0.020"/>
          <geom class="visual" type="cylinder" fromto="0 0 0.05 0 0 0.15005" size="0.06"/>
          <geom class="visual" type="capsule" fromto="0.0203 0 0.15005 0.0203 0.4318 0.15005" size="0.045"/>
          <body name="link4" pos="0.0203 0 0.15005" axisangle="1 0 0 -90">
            <inertial pos="0 0 0.4508" axisangle="1 0 0 90" mass="0.82" diaginertia="1.8e-3 1.3e-3 1.8e-3"/>
            <body name="link5" pos="0 0 0.4318" axisangle="1 0 0 90">
              <inertial pos="0 0 0" axisangle="1 0 0 -90" mass="0.34" diaginertia="0.3e-3 0.4e-3 0.3e-3"/>
              <geom class="visual" type="sphere" size="0.04"/>
              <body name="link6" axisangle="1 0 0 -90">
                <inertial pos="0 0 0.032" mass="0.09" diaginertia="0.15e-3 0.15e-3 0.04e-3"/>
                <site name="flange" size="0.01"/>
                <!-- Massless rigid probe along the flange z axis; its tip touches at the TCP. -->
                <geom name="probe_shaft" class="probe" type="cylinder" fromto="0 0 0 0 0 0.1" size="0.008"/>
                <geom name="probe_tip" class="probe" type="sphere" pos="0 0 0.1" size="0.01"/>
                <site name="tcp" pos="0 0 0.11" size="0.005"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="motor1" joint="joint1" class="joint1"/>
    <motor name="motor2" joint="joint2" class="joint2"/>
    <motor name="motor3" joint="joint3" class="joint3"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0 0"/>
  </keyframe>
</mujoco>
