<!-- flat floor, elliptic cone, impratio 10, contact time constant x1 (written by marta.scenes) -->
<mujoco model="marta_contact_elliptic_i10_s1">
  <include file="../../../src/marta/models/marta/marta.xml"/>

  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10" iterations="100" ls_iterations="50" tolerance="1e-8">
    <flag energy="disable"/>
  </option>
  <size memory="8M"/>

  <visual>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6" specular="0 0 0"/>
    <global offwidth="1280" offheight="960"/>
    <quality shadowsize="0"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.68 0.71 0.74"
             width="512" height="512" mark="edge" markrgb="0.5 0.5 0.5"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true" reflectance="0"/>
    <material name="bump" rgba="0.55 0.42 0.30 1"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.92 0.94 0.97" rgb2="0.6 0.7 0.8"
             width="256" height="256"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true" castshadow="false"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="0" condim="3" friction="1.0 0.005 0.0001"/>
  </worldbody>
</mujoco>
