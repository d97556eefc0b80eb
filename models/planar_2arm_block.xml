<!-- bfa example: one planar manipulator of two arms (0.5 m, 0.7 m) and one box obstacle.
     Start: arm stretched along +x. Goal: stretched along -x. The straight sweep through +y
     is blocked by the box, so the arm must go round the other way or fold. -->
<mujoco model="planar_2arm_block">
  <compiler angle="radian"/>
  <option gravity="0 0 0"/>
  <custom>
    <numeric name="bfa_cell" data="0.05"/>
    <numeric name="bfa_bounds" data="-2 -2 2 2"/>
  </custom>
  <worldbody>
    <geom name="block" type="box" pos="0 1.0 0" size="0.2 0.2 0.1" rgba="0.6 0.6 0.6 1"/>
    <body name="m1" pos="0 0 0">
      <joint name="m1_j1" type="hinge" axis="0 0 1"/>
      <geom name="m1_arm1" type="capsule" fromto="0 0 0 0.5 0 0" size="0.02"/>
      <body name="m1_b2" pos="0.5 0 0">
        <joint name="m1_j2" type="hinge" axis="0 0 1"/>
        <geom name="m1_arm2" type="capsule" fromto="0 0 0 0.7 0 0" size="0.02"/>
        <site name="m1_tip" pos="0.7 0 0"/>
      </body>
    </body>
  </worldbody>
  <keyframe>
    <key name="start" qpos="0 0"/>
    <key name="goal" qpos="3.14159265358979 0"/>
  </keyframe>
</mujoco>
