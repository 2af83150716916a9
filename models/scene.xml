<!-- The wind tunnel around the rig: test section, lights and cameras. Rendering only. -->
<mujoco model="rocket_gimbal_scene">
  <include file="rocket_gimbal.xml"/>

  <statistic center="0 0 0" extent="1.2"/>
  <visual>
    <headlight diffuse="0.5 0.5 0.5" ambient="0.25 0.25 0.25" specular="0 0 0"/>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.22 0.24 0.27" rgb2="0.3 0.32 0.35"
             width="300" height="300"/>
    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0"/>
    <material name="wall" rgba="0.75 0.8 0.85 0.15"/>
  </asset>

  <worldbody>
    <light name="top" pos="0 0 2.5" dir="0 0 -1" diffuse="0.7 0.7 0.7"/>
    <geom name="floor" type="plane" pos="0 0 -0.6" size="2 1 0.05" material="floor"
          contype="0" conaffinity="0"/>
    <geom name="back_wall" type="box" pos="0 0.7 0" size="2 0.005 0.6" material="wall"
          contype="0" conaffinity="0"/>
    <geom name="nacelle" type="cylinder" pos="0 0 -0.4" size="0.03 0.2" rgba="0.3 0.3 0.3 1"
          contype="0" conaffinity="0"/>
    <camera name="side" pos="0 -2.4 0.25" xyaxes="1 0 0 0 0.1 1" fovy="45"/>
    <camera name="front" pos="2.6 0 0.3" xyaxes="0 1 0 -0.1 0 1" fovy="40"/>
    <camera name="oblique" pos="1.6 -1.8 0.9" xyaxes="0.75 0.66 0 -0.25 0.28 0.93" fovy="45"/>
  </worldbody>
</mujoco>
