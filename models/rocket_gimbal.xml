<!--
  finrocket-sim: a four-fin rocket held at its centre of mass by a 3-axis gimbal.

  Axes (aircraft convention, as in the paper): the "tunnel" body turns MuJoCo's z-up world
  by 180 deg about x, so inside it x points upstream (into the wind), y right, z down.
  Chain: tunnel -> outer ring (yaw, z) -> inner ring (pitch, y) -> rocket (roll, x): the
  three gimbal angles are then the 3-2-1 Euler angles (Rz Ry Rx). The order is a preset
  parameter (gimbal.euler_order); the model builder rewrites the hinge axes for others.

  The numbers written here are placeholders in the right units. Every mass, inertia,
  length, gain and friction value is overwritten from the preset by
  finrocket_sim/model.py through MjSpec (never by editing this text): see README.md.
  All angles in this file are radians.
-->
<mujoco model="rocket_gimbal">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="RK4"/>

  <default>
    <default class="rig">
      <joint type="hinge" damping="0" armature="0" frictionloss="0"/>
      <geom contype="0" conaffinity="0" density="0"/>
      <default class="ring">
        <geom type="capsule" size="0.006" rgba="0.55 0.57 0.6 1"/>
      </default>
      <default class="rocket">
        <geom rgba="0.92 0.92 0.95 1"/>
      </default>
      <default class="fin">
        <joint range="-0.61 0.61"/>
        <geom type="box" rgba="0.85 0.2 0.15 1"/>
        <position kp="0.6" kv="0.012" ctrlrange="-0.61 0.61"/>
      </default>
      <default class="visual">
        <geom group="2"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="tunnel" quat="0 1 0 0">
      <body name="outer_ring" childclass="rig">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.02 0.01 0.01"/>
        <joint name="yaw" axis="0 0 1" range="-0.52 0.52"/>
        <geom name="outer_ring_0" class="ring" fromto="0 0.2 0 0 0 0.2"/>
        <geom name="outer_ring_1" class="ring" fromto="0 0 0.2 0 -0.2 0"/>
        <geom name="outer_ring_2" class="ring" fromto="0 -0.2 0 0 0 -0.2"/>
        <geom name="outer_ring_3" class="ring" fromto="0 0 -0.2 0 0.2 0"/>
        <body name="inner_ring">
          <inertial pos="0 0 0" mass="0.35" diaginertia="0.009 0.0045 0.0045"/>
          <joint name="pitch" axis="0 1 0" range="-0.52 0.52"/>
          <geom name="inner_ring_0" class="ring" fromto="0 0.16 0 0 0 0.16"/>
          <geom name="inner_ring_1" class="ring" fromto="0 0 0.16 0 -0.16 0"/>
          <geom name="inner_ring_2" class="ring" fromto="0 -0.16 0 0 0 -0.16"/>
          <geom name="inner_ring_3" class="ring" fromto="0 0 -0.16 0 0.16 0"/>
          <body name="rocket" childclass="rocket">
            <inertial pos="0 0 0" mass="4.4" diaginertia="0.043 0.359 0.359"/>
            <joint name="roll" axis="1 0 0" class="rig"/>
            <geom name="tube" class="rig" type="cylinder" fromto="0.585 0 0 -0.653 0 0"
                  size="0.04" rgba="0.92 0.92 0.95 1"/>
            <geom name="nose" class="rig" type="ellipsoid" pos="0.585 0 0"
                  size="0.1 0.04 0.04" rgba="0.2 0.35 0.8 1"/>
            <geom name="roll_race" class="rig" type="cylinder" fromto="0.01 0 0 -0.01 0 0"
                  size="0.12" rgba="0.4 0.4 0.45 0.6"/>
            <site name="imu" pos="0 0 0" size="0.01"/>
            <body name="fin1_body" pos="-0.62 0.11 0" childclass="fin">
              <inertial pos="0 0 0" mass="0.02" diaginertia="1e-5 1e-5 1e-5"/>
              <joint name="fin1" axis="0 1 0"/>
              <geom name="fin1" size="0.022 0.07 0.0015" pos="-0.011 0 0"/>
              <site name="fin1_cp" size="0.005"/>
            </body>
            <body name="fin2_body" pos="-0.62 0 0.11" quat="0.70710678 0.70710678 0 0"
                  childclass="fin">
              <inertial pos="0 0 0" mass="0.02" diaginertia="1e-5 1e-5 1e-5"/>
              <joint name="fin2" axis="0 1 0"/>
              <geom name="fin2" size="0.022 0.07 0.0015" pos="-0.011 0 0"/>
              <site name="fin2_cp" size="0.005"/>
            </body>
            <body name="fin3_body" pos="-0.62 -0.11 0" quat="0 1 0 0" childclass="fin">
              <inertial pos="0 0 0" mass="0.02" diaginertia="1e-5 1e-5 1e-5"/>
              <joint name="fin3" axis="0 1 0"/>
              <geom name="fin3" size="0.022 0.07 0.0015" pos="-0.011 0 0"/>
              <site name="fin3_cp" size="0.005"/>
            </body>
            <body name="fin4_body" pos="-0.62 0 -0.11" quat="0.70710678 -0.70710678 0 0"
                  childclass="fin">
              <inertial pos="0 0 0" mass="0.02" diaginertia="1e-5 1e-5 1e-5"/>
              <joint name="fin4" axis="0 1 0"/>
              <geom name="fin4" size="0.022 0.07 0.0015" pos="-0.011 0 0"/>
              <site name="fin4_cp" size="0.005"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="fin1" joint="fin1" class="fin"/>
    <position name="fin2" joint="fin2" class="fin"/>
    <position name="fin3" joint="fin3" class="fin"/>
    <position name="fin4" joint="fin4" class="fin"/>
  </actuator>

  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
  </sensor>

  <keyframe>
    <key name="trim" qpos="0 0 0 0 0 0 0" ctrl="0 0 0 0"/>
  </keyframe>
</mujoco>
