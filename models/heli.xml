<!--
  Evolution-EX small-scale helicopter (thesis "Low-level control of small scale helicopter using Soft
  Actor-Critic method", docs/MODEL.md; models/README.md gives the source of every number). Mass and
  inertia: docs/MODEL.md (Izz 1.9, not the thesis's 2.0, which no rigid body has); a test checks them
  against aero.HeliParams. MuJoCo hosts only the rigid body: the rotor and fuselage aerodynamics come
  from the `aero` package through the free joint's qfrc_applied (so the inertial pos must stay 0 0 0:
  the hosts check it), and density="0" and viscosity="0" keep MuJoCo from adding drag of its own.
  Frames: MuJoCo world is z-up; the NED hover set-point is the site "setpoint" of scene.xml (this file
  describes the helicopter alone, as MuJoCo Menagerie's robot files do). The body frame is x forward,
  y left, z up (FRD rotated by pi about x).
  Geom names: a part's name, then side or index words (_left, _right, _front, _rear, _1, _2), and a rotor's
  parts start with the rotor's name (main_rotor_, tail_rotor_); viz/mjcf_geometry.py groups them by this rule.
  userdata holds the non-rigid-body state: [a b c d | wind_n wind_e wind_d] (flapping [rad], NED wind [m/s]).
  The four actuators carry the control inputs U [rad] in data.ctrl with zero gear: they apply no force
  themselves (aero does, from ctrl), so the keyframe and MuJoCo's own tools see the controls.
-->
<mujoco model="heli">
  <compiler angle="radian" autolimits="true"/>

  <!-- No joint has damping, so MuJoCo's damper pass only costs time (about 15 % of a step of the batched
       model, bit-identical flights): it is switched off. -->
  <option timestep="0.003" integrator="Euler" density="0" viscosity="0" gravity="0 0 -9.81">
    <flag damper="disable"/>
  </option>

  <size nuserdata="7"/>

  <default>
    <default class="heli">
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
        <default class="rotor_disc">
          <geom type="cylinder" material="rotor_blur"/>
        </default>
      </default>
      <default class="collision">
        <geom group="3" density="0" condim="3" friction="0.8"/>
      </default>
      <site group="4" size="0.03" rgba="1 0.2 0.2 1"/>
    </default>
    <!-- The control inputs: zero gear, they apply no force (models/README.md). -->
    <default class="control">
      <general gear="0 0 0 0 0 0"/>
    </default>
  </default>

  <asset>
    <!-- self, effector, target (+ _default, _highlight): the materials dm_control's reward visualisation
         blends from default to highlight as the reward rises (suite.base.Task, visualize_reward=True). -->
    <material name="self" rgba="0.85 0.18 0.12 1" specular="0.4" shininess="0.5"/>
    <material name="self_default" rgba="0.85 0.18 0.12 1"/>
    <material name="self_highlight" rgba="0.15 0.7 0.3 1"/>
    <material name="effector" rgba="0.15 0.15 0.17 1"/>
    <material name="effector_default" rgba="0.15 0.15 0.17 1"/>
    <material name="effector_highlight" rgba="0.15 0.7 0.3 1"/>
    <material name="target" rgba="0.1 0.9 0.2 0.6"/>
    <material name="target_default" rgba="0.1 0.9 0.2 0.6"/>
    <material name="target_highlight" rgba="0.3 1 0.3 0.9"/>
    <material name="dark" rgba="0.15 0.15 0.17 1"/>
    <material name="metal" rgba="0.6 0.62 0.65 1" specular="0.6"/>
    <material name="canopy" rgba="0.2 0.35 0.5 0.8" specular="0.8"/>
    <material name="rotor_blur" rgba="0.2 0.2 0.2 0.25"/>
  </asset>

  <worldbody>
    <body name="heli" pos="0 0 5" childclass="heli">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="11.5" diaginertia="0.3 1.6 1.9"/>
      <camera name="chase" mode="trackcom" pos="-4 0 1.5" xyaxes="0 -1 0 0.35 0 1"/>
      <geom name="fuselage" class="visual" type="ellipsoid" size="0.45 0.15 0.2" pos="0.05 0 0"
        material="self"/>
      <geom name="canopy" class="visual" type="ellipsoid" size="0.2 0.11 0.12" pos="0.3 0 0.08"
        material="canopy"/>
      <geom name="tail_boom" class="visual" type="capsule" size="0.03" fromto="-0.3 0 0.05 -1.22 0 0"
        material="self"/>
      <geom name="fin" class="visual" type="box" size="0.1 0.005 0.12" pos="-1.12 0 0.1" euler="0 -0.3 0"
        material="self"/>
      <geom name="mast" class="visual" type="cylinder" size="0.015" fromto="0 0 0.15 0 0 0.34" material="metal"/>
      <!-- The rotors are drawn where they would be seen, not at the aerodynamic hubs (the sites below):
           the main rotor at the mast top, 2 cm above main_rotor_hub (z = 0.32 m, thesis z_cg), and the tail
           rotor 4 cm to the side of the boom from tail_rotor_hub (x = -1.22 m, thesis x_tr). Only the
           sites enter the physics (none, in fact: aero holds the hub positions); the geoms are visual. -->
      <geom name="main_rotor_disc" class="rotor_disc" size="0.95 0.004" pos="0 0 0.34"/>
      <geom name="main_rotor_blade_1" class="visual" type="box" size="0.47 0.041 0.003" pos="0.48 0 0.34"
        material="effector"/>
      <geom name="main_rotor_blade_2" class="visual" type="box" size="0.47 0.041 0.003" pos="-0.48 0 0.34"
        material="effector"/>
      <geom name="main_rotor_flybar" class="visual" type="capsule" size="0.006" fromto="0 -0.35 0.29 0 0.35 0.29"
        material="metal"/>
      <geom name="main_rotor_paddle_left" class="visual" type="box" size="0.04 0.04 0.003" pos="0 0.37 0.29"
        material="dark"/>
      <geom name="main_rotor_paddle_right" class="visual" type="box" size="0.04 0.04 0.003" pos="0 -0.37 0.29"
        material="dark"/>
      <geom name="tail_rotor_disc" class="rotor_disc" size="0.15 0.004" pos="-1.22 -0.04 0"
        euler="1.5708 0 0"/>
      <geom name="skid_left" class="collision" type="capsule" size="0.012" fromto="0.35 0.25 -0.36 -0.35 0.25 -0.36"
        material="metal"/>
      <geom name="skid_right" class="collision" type="capsule" size="0.012"
        fromto="0.35 -0.25 -0.36 -0.35 -0.25 -0.36" material="metal"/>
      <geom name="strut_front_left" class="visual" type="capsule" size="0.01" fromto="0.15 0.25 -0.36 0.1 0 -0.15"
        material="metal"/>
      <geom name="strut_front_right" class="visual" type="capsule" size="0.01"
        fromto="0.15 -0.25 -0.36 0.1 0 -0.15" material="metal"/>
      <geom name="strut_rear_left" class="visual" type="capsule" size="0.01" fromto="-0.2 0.25 -0.36 -0.15 0 -0.15"
        material="metal"/>
      <geom name="strut_rear_right" class="visual" type="capsule" size="0.01"
        fromto="-0.2 -0.25 -0.36 -0.15 0 -0.15" material="metal"/>
      <site name="cg" pos="0 0 0"/>
      <site name="main_rotor_hub" pos="0 0 0.32"/>
      <site name="tail_rotor_hub" pos="-1.22 0 0"/>
    </body>
  </worldbody>

  <!-- Control inputs [rad]: ranges are the physical limits of the swashplate and tail pitch. -->
  <actuator>
    <general name="collective" class="control" joint="root" ctrlrange="-0.1 0.35"/>
    <general name="lateral_cyclic" class="control" joint="root" ctrlrange="-0.35 0.35"/>
    <general name="longitudinal_cyclic" class="control" joint="root" ctrlrange="-0.35 0.35"/>
    <general name="pedal" class="control" joint="root" ctrlrange="-0.6 0.4"/>
  </actuator>

  <!-- Hover trim of docs/MODEL.md (exact inflow): roll phi = -0.048584 rad (NED), i.e. a MuJoCo rotation of
       -0.048584 rad about x; flapping 0; controls d_col = 0.119266, d_ped = -0.142737 rad. -->
  <keyframe>
    <key name="hover" qpos="0 0 5 0.99970494 -0.02429 0 0"
      ctrl="0.119266 0 0 -0.142737"/>
  </keyframe>
</mujoco>
