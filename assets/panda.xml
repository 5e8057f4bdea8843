<!--
  Franka Emika Panda, written for mccb from the arm's published kinematic constants.

  Kinematics: Franka's modified Denavit-Hartenberg table (Craig convention,
  T_i = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(q_i) TransZ(d_i)):

      joint   a (m)     d (m)    alpha (rad)
        1     0         0.333     0
        2     0         0        -pi/2
        3     0         0.316     pi/2
        4     0.0825    0         pi/2
        5    -0.0825    0.384    -pi/2
        6     0         0         pi/2
        7     0.088     0         pi/2
     flange   0         0.107     0

  so each body sits at pos = (a, 0, 0) + RotX(alpha) (0, 0, d) with quat = RotX(alpha) and
  a hinge about its local z. The hand is mounted on the flange turned -45 deg about z, as on
  the real arm; the tool centre point (site "tcp") is between the fingertips, 0.1034 m from
  the flange along its z axis (Franka's flange-to-TCP offset). With the arm in the ready
  pose the tcp z axis points down.

  Limits: Franka's joint position limits (rad) and velocity limits (rad/s, 2.175 for joints
  1-4, 2.61 for 5-7, stored in the <custom> numeric "panda_velocity_limits"); torque limits
  87 N m (joints 1-4) and 12 N m (5-7) as actuator force ranges.

  Geometry: primitives only (capsules, cylinders, boxes), shaped like the real links, used
  for collision and for visuals. Arm geoms have contype=2 conaffinity=1 so the arm collides
  with the world and props (contype=1 conaffinity=3 in the scenes) but never with itself.
  Masses are Franka's identified link masses; inertias follow from the geoms.

  Actuation: one position servo per joint (ctrl = target angle), gravity compensated bodies
  (gravcomp=1), so the servos only track. The fingers are two slide joints driven by one
  position servo each (0 = closed, 0.04 = open).

  Names used by mccb (see sim/robot.py): joints joint1..joint7, finger_joint1/2, actuators
  actuator1..actuator7 and finger_actuator1/2, bodies link0..link7, hand, left_finger,
  right_finger, site tcp. These match MuJoCo Menagerie's franka_emika_panda where it has
  them.
-->
<mujoco model="panda">
  <compiler angle="radian" autolimits="true"/>

  <custom>
    <numeric name="panda_velocity_limits" data="2.175 2.175 2.175 2.175 2.61 2.61 2.61"/>
  </custom>

  <default>
    <default class="panda">
      <joint type="hinge" axis="0 0 1" armature="0.1" damping="0.5" range="-2.8973 2.8973"/>
      <geom contype="2" conaffinity="1" condim="3" friction="0.8 0.02 0.001" group="0"
            rgba="0.92 0.93 0.94 1" solref="0.005 1"/>
      <position ctrlrange="-2.8973 2.8973" forcerange="-87 87"/>
      <default class="dark">
        <geom rgba="0.25 0.25 0.27 1"/>
      </default>
      <default class="finger">
        <joint type="slide" axis="0 1 0" range="0 0.04" armature="0.01" damping="5"/>
        <geom rgba="0.25 0.25 0.27 1" friction="1.2 0.02 0.001"/>
        <position ctrlrange="0 0.04" forcerange="-40 40" kp="400" kv="20"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="link0" childclass="panda">
      <geom name="link0_base" type="cylinder" size="0.075 0.005" pos="-0.02 0 0.005" class="dark" mass="0.2"/>
      <geom name="link0_column" type="cylinder" size="0.06 0.07" pos="0 0 0.08" mass="0.3"/>
      <geom name="link0_back" type="box" size="0.05 0.055 0.045" pos="-0.08 0 0.05" mass="0.13"/>
      <body name="link1" pos="0 0 0.333" gravcomp="1">
        <joint name="joint1"/>
        <geom name="link1_column" type="capsule" size="0.06" fromto="0 0 -0.19 0 0 -0.07" mass="3.5"/>
        <geom name="link1_shoulder" type="cylinder" size="0.06 0.06" quat="0.7071068 0.7071068 0 0" mass="1.47"/>
        <body name="link2" quat="0.7071068 -0.7071068 0 0" gravcomp="1">
          <joint name="joint2" range="-1.7628 1.7628"/>
          <geom name="link2_shoulder" type="cylinder" size="0.06 0.055" mass="0.25" class="dark"/>
          <geom name="link2_arm" type="capsule" size="0.06" fromto="0 -0.06 0 0 -0.16 0" mass="0.4"/>
          <body name="link3" pos="0 -0.316 0" quat="0.7071068 0.7071068 0 0" gravcomp="1">
            <joint name="joint3"/>
            <geom name="link3_arm" type="capsule" size="0.06" fromto="0 0 -0.15 0 0 -0.06" mass="2.0"/>
            <geom name="link3_elbow" type="capsule" size="0.055" fromto="0 0 -0.02 0.08 0 -0.02" mass="1.23"/>
            <body name="link4" pos="0.0825 0 0" quat="0.7071068 0.7071068 0 0" gravcomp="1">
              <joint name="joint4" range="-3.0718 -0.0698"/>
              <geom name="link4_elbow" type="cylinder" size="0.055 0.055" mass="1.8" class="dark"/>
              <geom name="link4_arm" type="capsule" size="0.055" fromto="-0.01 0.03 0 -0.0825 0.1 0" mass="1.79"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="0.7071068 -0.7071068 0 0" gravcomp="1">
                <joint name="joint5"/>
                <geom name="link5_arm" type="capsule" size="0.05" fromto="0 0 -0.25 0 0 -0.1" mass="0.8"/>
                <geom name="link5_wrist" type="capsule" size="0.045" fromto="0 0.03 -0.1 0 0.02 -0.03" mass="0.43"/>
                <body name="link6" quat="0.7071068 0.7071068 0 0" gravcomp="1">
                  <joint name="joint6" range="-0.0175 3.7525"/>
                  <geom name="link6_wrist" type="cylinder" size="0.05 0.045" pos="0 0 -0.01" mass="1.0" class="dark"/>
                  <geom name="link6_arm" type="capsule" size="0.04" fromto="0.01 0 0 0.088 0 0" mass="0.67"/>
                  <body name="link7" pos="0.088 0 0" quat="0.7071068 0.7071068 0 0" gravcomp="1">
                    <joint name="joint7"/>
                    <geom name="link7_flange" type="cylinder" size="0.045 0.035" pos="0 0 0.065" mass="0.6"/>
                    <geom name="link7_ring" type="cylinder" size="0.04 0.0125" pos="0 0 0.0945" mass="0.135" class="dark"/>
                    <body name="hand" pos="0 0 0.107" quat="0.9238795 0 0 -0.3826834" gravcomp="1">
                      <geom name="hand_mount" type="cylinder" size="0.04 0.006" pos="0 0 0.006" mass="0.1" class="dark"/>
                      <geom name="hand_body" type="box" size="0.022 0.1 0.026" pos="0 0 0.0324" mass="0.63"/>
                      <site name="tcp" pos="0 0 0.1034" size="0.006" rgba="1 0.4 0 1" group="4"/>
                      <body name="left_finger" pos="0 0 0.0584" gravcomp="1">
                        <joint name="finger_joint1" class="finger"/>
                        <geom name="left_finger_pad" type="box" size="0.0105 0.009 0.0225" pos="0 0.009 0.0225" mass="0.015" class="finger"/>
                      </body>
                      <body name="right_finger" pos="0 0 0.0584" quat="0 0 0 1" gravcomp="1">
                        <joint name="finger_joint2" class="finger"/>
                        <geom name="right_finger_pad" type="box" size="0.0105 0.009 0.0225" pos="0 0.009 0.0225" mass="0.015" class="finger"/>
                      </body>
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

  <contact>
    <exclude body1="link7" body2="hand"/>
  </contact>

  <actuator>
    <position class="panda" name="actuator1" joint="joint1" kp="4500" kv="450"/>
    <position class="panda" name="actuator2" joint="joint2" kp="4500" kv="450" ctrlrange="-1.7628 1.7628"/>
    <position class="panda" name="actuator3" joint="joint3" kp="3500" kv="350"/>
    <position class="panda" name="actuator4" joint="joint4" kp="3500" kv="350" ctrlrange="-3.0718 -0.0698"/>
    <position class="panda" name="actuator5" joint="joint5" kp="2000" kv="200" forcerange="-12 12"/>
    <position class="panda" name="actuator6" joint="joint6" kp="2000" kv="200" forcerange="-12 12" ctrlrange="-0.0175 3.7525"/>
    <position class="panda" name="actuator7" joint="joint7" kp="2000" kv="200" forcerange="-12 12"/>
    <position class="finger" name="finger_actuator1" joint="finger_joint1"/>
    <position class="finger" name="finger_actuator2" joint="finger_joint2"/>
  </actuator>

  <keyframe>
    <!-- Franka's "ready" pose: tool pointing down, 0.31 m in front of the base. -->
    <key name="home" qpos="0 -0.785398 0 -2.356194 0 1.570796 0.785398 0 0"
         ctrl="0 -0.785398 0 -2.356194 0 1.570796 0.785398 0 0"/>
  </keyframe>
</mujoco>
