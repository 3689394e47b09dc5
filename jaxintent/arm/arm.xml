<!--
  A 7-DoF arm with the kinematics of the Franka Emika Panda, for the handover robot.

  Kinematics: the Panda's modified Denavit-Hartenberg chain (Craig's convention,
  T_i = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i)), as published by
  Franka Emika (FCI documentation, "Robot and interface specifications"):

      joint   a_{i-1} (m)   d_i (m)   alpha_{i-1}
        1       0           0.333       0
        2       0           0           -pi/2
        3       0           0.316       pi/2
        4       0.0825      0           pi/2
        5      -0.0825      0.384       -pi/2
        6       0           0           pi/2
        7       0.088       0           pi/2
      flange    0           0.107       0

  Each link body below is exactly one DH row: its frame at theta = 0 is
  pos = (a, -sin(alpha) d, cos(alpha) d), quat = RotX(alpha), and its hinge turns about
  the body's z axis through the body's origin. jaxintent.arm.kinematics reads the table
  back from these bodies (and refuses a body that is not such a row), so this file is the
  only copy of the numbers. Joint ranges, velocity limits (2.175 rad/s for joints 1-4,
  2.61 rad/s for 5-7) and torque limits (87 N m for joints 1-4, 12 N m for 5-7) are the
  published Panda limits.

  The model holds the arm only, base at the origin facing +x. The table, the intentions'
  locations and the human's hand (a mocap body) are added to the scene from the scenario
  with mujoco.MjSpec. Geoms are capsules and spheres only, with contacts off
  (contype = conaffinity = 0): whoever builds the scene adds the few explicit contact
  pairs it needs, so MJX never tests arm links against each other. The gripper is rigid
  (two capsule fingers, no finger joints), so the model has exactly 7 degrees of freedom.
  Link masses are the Panda's (rounded); inertias come from the capsule shapes.
-->
<mujoco model="jaxintent_arm">
  <compiler angle="radian" autolimits="true"/>

  <!-- MJX performance guide: implicitfast, few solver and line-search iterations,
       Euler damping off (joint damping is handled implicitly by implicitfast). -->
  <option timestep="0.002" integrator="implicitfast" iterations="4" ls_iterations="8">
    <flag eulerdamp="disable"/>
  </option>

  <custom>
    <!-- Published Panda joint velocity limits (rad/s); MJCF has no velocity-limit
         attribute, so they live here. -->
    <numeric name="joint_velocity_limit" data="2.175 2.175 2.175 2.175 2.61 2.61 2.61"/>
  </custom>

  <default>
    <joint type="hinge" axis="0 0 1" damping="1" armature="0.1"/>
    <geom contype="0" conaffinity="0" rgba="0.92 0.92 0.92 1"/>
    <default class="big">
      <!-- Joints 1-4: 87 N m drives. -->
      <position kp="4500" kv="450" forcerange="-87 87" inheritrange="1"/>
    </default>
    <default class="small">
      <!-- Joints 5-7: 12 N m drives. -->
      <position kp="2000" kv="200" forcerange="-12 12" inheritrange="1"/>
    </default>
  </default>

  <worldbody>
    <body name="link0">
      <geom name="link0" type="capsule" fromto="0 0 0.02 0 0 0.23" size="0.07" mass="3.1"/>
      <body name="link1" pos="0 0 0.333">
        <joint name="joint1" range="-2.8973 2.8973"/>
        <geom name="link1" type="capsule" fromto="0 0 -0.19 0 0 -0.03" size="0.065" mass="4.97"/>
        <body name="link2" pos="0 0 0" quat="1 -1 0 0">
          <joint name="joint2" range="-1.7628 1.7628"/>
          <geom name="link2" type="capsule" fromto="0 0 -0.06 0 0 0.06" size="0.06" mass="0.65"/>
          <body name="link3" pos="0 -0.316 0" quat="1 1 0 0">
            <joint name="joint3" range="-2.8973 2.8973"/>
            <geom name="link3" type="capsule" fromto="0 0 -0.24 0 0 -0.06" size="0.055"
                  mass="3.23"/>
            <body name="link4" pos="0.0825 0 0" quat="1 1 0 0">
              <joint name="joint4" range="-3.0718 -0.0698"/>
              <geom name="link4" type="capsule" fromto="0 0 -0.05 0 0 0.05" size="0.055"
                    mass="3.59"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="1 -1 0 0">
                <joint name="joint5" range="-2.8973 2.8973"/>
                <geom name="link5" type="capsule" fromto="0 0 -0.26 0 0 -0.05" size="0.05"
                      mass="1.23"/>
                <body name="link6" pos="0 0 0" quat="1 1 0 0">
                  <joint name="joint6" range="-0.0175 3.7525"/>
                  <geom name="link6" type="capsule" fromto="0 0 -0.03 0.088 0 -0.03"
                        size="0.045" mass="1.67"/>
                  <body name="link7" pos="0.088 0 0" quat="1 1 0 0">
                    <joint name="joint7" range="-2.8973 2.8973"/>
                    <geom name="link7" type="capsule" fromto="0 0 0.01 0 0 0.08" size="0.04"
                          mass="0.74"/>
                    <!-- Flange (d = 0.107); the hand is mounted turned -pi/4 about z, as
                         the Panda hand is. -->
                    <body name="hand" pos="0 0 0.107"
                          quat="0.9238795325112867 0 0 -0.3826834323650898">
                      <site name="flange" size="0.01" rgba="0 0 1 1"/>
                      <geom name="palm" type="capsule" fromto="0 -0.08 0.03 0 0.08 0.03"
                            size="0.025" mass="0.55"/>
                      <geom name="finger_left" type="capsule" fromto="0 0.035 0.05 0 0.02 0.11"
                            size="0.01" mass="0.09"/>
                      <geom name="finger_right" type="capsule"
                            fromto="0 -0.035 0.05 0 -0.02 0.11" size="0.01" mass="0.09"/>
                      <!-- Tool centre point between the fingertips (Panda hand: 0.1034 m
                           beyond the flange): what the handover brings to the person. -->
                      <site name="end_effector" pos="0 0 0.1034" size="0.012" rgba="1 0 0 1"/>
                      <geom name="grip_centre" type="sphere" pos="0 0 0.1034" size="0.006"
                            mass="0.001" rgba="1 0 0 0.5"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="joint1" joint="joint1" class="big"/>
    <position name="joint2" joint="joint2" class="big"/>
    <position name="joint3" joint="joint3" class="big"/>
    <position name="joint4" joint="joint4" class="big"/>
    <position name="joint5" joint="joint5" class="small"/>
    <position name="joint6" joint="joint6" class="small"/>
    <position name="joint7" joint="joint7" class="small"/>
  </actuator>

  <keyframe>
    <!-- The Panda's "ready" pose: the robot's parking posture and where every reach
         starts. -->
    <key name="home"
         qpos="0 -0.7853981633974483 0 -2.356194490192345 0 1.5707963267948966 0.7853981633974483"
         ctrl="0 -0.7853981633974483 0 -2.356194490192345 0 1.5707963267948966 0.7853981633974483"/>
  </keyframe>
</mujoco>
