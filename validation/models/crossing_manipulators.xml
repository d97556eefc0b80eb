<!-- bfa validation model: two planar manipulators of two arms (0.5 m, 0.35 m) whose bases are
     0.8 m apart, with posts outside them. Both turn from pointing down to pointing up; the posts
     block the outer way round, so both swing through the middle at once. The planner ignores
     collisions between arms (like the paper), so the plan is expected to show
     inter-manipulator contacts: the `crossing_manipulators` case pins them. -->
<mujoco model="crossing_manipulators">
  <compiler angle="radian"/>
  <option gravity="0 0 0"/>
  <custom>
    <numeric name="bfa_cell" data="0.05"/>
    <numeric name="bfa_bounds" data="-2 -2 2 2"/>
  </custom>
  <worldbody>
    <geom name="post_left" type="box" pos="-1.05 0 0" size="0.1 0.1 0.1" rgba="0.55 0.57 0.6 1"/>
    <geom name="post_right" type="box" pos="1.05 0 0" size="0.1 0.1 0.1" rgba="0.55 0.57 0.6 1"/>
    <body name="left" pos="-0.4 0 0">
      <joint name="left_j1" type="hinge" axis="0 0 1"/>
      <geom name="left_arm1" type="capsule" fromto="0 0 0 0.5 0 0" size="0.02" rgba="0.2 0.45 0.85 1"/>
      <body name="left_b2" pos="0.5 0 0">
        <joint name="left_j2" type="hinge" axis="0 0 1"/>
        <geom name="left_arm2" type="capsule" fromto="0 0 0 0.35 0 0" size="0.02" rgba="0.2 0.45 0.85 1"/>
        <site name="left_tip" pos="0.35 0 0" size="0.015"/>
      </body>
    </body>
    <body name="right" pos="0.4 0 0">
      <joint name="right_j1" type="hinge" axis="0 0 1"/>
      <geom name="right_arm1" type="capsule" fromto="0 0 0 0.5 0 0" size="0.02" rgba="0.9 0.5 0.15 1"/>
      <body name="right_b2" pos="0.5 0 0">
        <joint name="right_j2" type="hinge" axis="0 0 1"/>
        <geom name="right_arm2" type="capsule" fromto="0 0 0 0.35 0 0" size="0.02" rgba="0.9 0.5 0.15 1"/>
        <site name="right_tip" pos="0.35 0 0" size="0.015"/>
      </body>
    </body>
  </worldbody>
  <keyframe>
    <key name="start" qpos="-1.5708 0 -1.5708 0"/>
    <key name="goal" qpos="1.5708 0 1.5708 0"/>
  </keyframe>
</mujoco>
