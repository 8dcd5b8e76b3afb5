<mujoco model="heli scene">
  <!-- The world the helicopter flies in (MuJoCo Menagerie's split: heli.xml describes the model alone).
       The set-point and the fixed camera come before the include, so that they keep ids 0 (site, camera). -->
  <worldbody>
    <site name="setpoint" pos="0 0 5" size="0.05" material="target" group="1"/>
    <camera name="fixed" pos="0 -8 5.5" xyaxes="1 0 0 0 0.06 1"/>
  </worldbody>

  <include file="heli.xml"/>

  <!-- The free camera (dm_control's viewer, `heli view`, opens on it) looks at the set-point, where the
       helicopter flies: from centre 0 0 4 it sat off the top edge of the window. -->
  <statistic center="0 0 5" extent="4"/>

  <visual>
    <!-- Shadows and multisampling off: software EGL renders 640x480 in ~11 ms instead of ~300 ms. -->
    <quality shadowsize="0" offsamples="0"/>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-20" offwidth="1280" offheight="960"/>
  </visual>

  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.55 0.72 0.9" rgb2="0.95 0.97 1" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.35 0.5 0.3" rgb2="0.3 0.45 0.25"
      markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 20" dir="0 0 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane"/>
  </worldbody>
</mujoco>
