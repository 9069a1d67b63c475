<mujoco model="parallel_jaw_gripper">
  <!--
    A parallel-jaw gripper built from primitives (issue 10), for upright_jax.grasp.

    No arm and no inverse kinematics: the free "hand" body is pulled onto the mocap body
    "gripper_target" by a weld equality, and the episode moves the mocap.  The hand and its fingers
    have gravity compensation, so the weld only carries the grasped object.  The weld is compliant
    (solref 20 ms, solimp 0.6-0.7: the hand gives way by millimetres under the 25 N grip), like a
    compliant wrist: when one pad touches first, the hand centres itself on the object instead of
    pushing it across the table (a stiff weld, solimp 0.95-0.99, jammed lying bottles and mugs
    between one pad and the table).

    Hand frame (also the mocap frame): the origin is the tool centre point (TCP), midway between the
    finger pads; -z is the approach direction (palm above, fingertips below), y is the closing axis,
    x = y × z is the pads' width.  The two fingers slide along ±y on coupled joints (an equality
    keeps finger_right = finger_left); one position actuator drives finger_left.  A joint value q
    puts each pad's inner face at |y| = q: the opening is 2q, from 0 to 0.11 m.

    upright_jax.grasp.scene reads this file and merges it into the scene (defaults, worldbody,
    contact, equality, actuator).  It also loads on its own: python -m mujoco.viewer assets/gripper.xml
  -->
  <default>
    <default class="gripper">
      <geom type="box" contype="1" conaffinity="1" condim="4" friction="1.5 0.03 0.0001"
            solref="0.004 1" solimp="0.95 0.99 0.001" rgba="0.28 0.30 0.36 1" group="0"/>
      <default class="pad">
        <geom rgba="0.85 0.45 0.15 1"/>
      </default>
      <joint type="slide" axis="0 1 0" range="0 0.055" damping="20" armature="0.01"/>
    </default>
  </default>

  <worldbody>
    <body name="gripper_target" mocap="true" pos="0 0 0.6"/>
    <body name="hand" pos="0 0 0.6" gravcomp="1">
      <freejoint name="hand_free"/>
      <!-- palm: bottom face at z = 0.05; the fingers hang 0.07 below it -->
      <geom name="palm" class="gripper" size="0.025 0.085 0.015" pos="0 0 0.065" mass="0.6"/>
      <body name="finger_left" gravcomp="1">
        <joint name="finger_left" class="gripper"/>
        <geom name="finger_left" class="pad" size="0.0125 0.006 0.035" pos="0 0.006 0.015" mass="0.05"/>
      </body>
      <body name="finger_right" gravcomp="1">
        <joint name="finger_right" class="gripper" axis="0 -1 0"/>
        <geom name="finger_right" class="pad" size="0.0125 0.006 0.035" pos="0 -0.006 0.015" mass="0.05"/>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="finger_left" body2="finger_right"/>
  </contact>

  <equality>
    <weld name="hand_weld" body1="gripper_target" body2="hand" relpose="0 0 0 1 0 0 0"
          solref="0.02 1" solimp="0.6 0.7 0.001"/>
    <joint name="finger_coupling" joint1="finger_right" joint2="finger_left" polycoef="0 1 0 0 0"
           solref="0.005 1"/>
  </equality>

  <actuator>
    <!-- ctrl = target joint value; closing commands -0.02 so the force saturates at the cap -->
    <position name="grip" joint="finger_left" kp="3000" kv="30" ctrlrange="-0.02 0.055" forcerange="-25 25"/>
  </actuator>
</mujoco>
