<!--
  The Franka Hand alone, written for mccb with primitive geometry: the hand of assets/panda.xml
  (the same geoms, masses and finger servos), to mount on an arm that has no hand of its own,
  such as MuJoCo Menagerie's franka_fr3/fr3.xml when no hand.xml lies beside it.

  Its frame is the flange's turned as the hand is mounted (mccb mounts it at the flange turned
  -45 deg about z, franka_ros' panda_hand_joint); the fingertip pads end 0.1034 m along its z
  axis, Franka's flange-to-TCP offset. The fingers are two slide joints driven by one position
  servo each (0 = closed, 0.04 = open).
-->
<mujoco model="hand">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="hand">
      <geom contype="2" conaffinity="1" condim="3" friction="0.8 0.02 0.001" group="0"
            rgba="0.92 0.93 0.94 1" solref="0.005 1"/>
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
    <body name="hand" childclass="hand">
      <geom name="hand_mount" type="cylinder" size="0.04 0.006" pos="0 0 0.006" mass="0.1" class="dark"/>
      <geom name="hand_body" type="box" size="0.022 0.1 0.026" pos="0 0 0.0324" mass="0.63"/>
      <body name="left_finger" pos="0 0 0.0584">
        <joint name="finger_joint1" class="finger"/>
        <geom name="left_finger_pad" type="box" size="0.0105 0.009 0.0225" pos="0 0.009 0.0225" mass="0.015" class="finger"/>
      </body>
      <body name="right_finger" pos="0 0 0.0584" quat="0 0 0 1">
        <joint name="finger_joint2" class="finger"/>
        <geom name="right_finger_pad" type="box" size="0.0105 0.009 0.0225" pos="0 0.009 0.0225" mass="0.015" class="finger"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position class="finger" name="finger_actuator1" joint="finger_joint1"/>
    <position class="finger" name="finger_actuator2" joint="finger_joint2"/>
  </actuator>
</mujoco>
