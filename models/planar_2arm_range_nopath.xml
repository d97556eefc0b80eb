<!-- Two planar arms whose base joint is limited to +-1.6 rad, with a post on the +x axis: the
     first arm cannot sweep past the post from +1.0 rad to -1.0 rad, and the way round the back
     leaves the range. The obstacles alone allow a path (the obstacle-only plan of allow-arm-contacts); inside
     the ranges there is none, which the tower over points and attitudes proves (exit 3). -->
<mujoco model="planar_2arm_range_nopath">
  <compiler angle="radian"/>
  <option gravity="0 0 0"/>
  <custom>
    <numeric name="bfa_cell" data="0.05"/>
    <numeric name="bfa_bounds" data="-1.0 -1.0 1.0 1.0"/>
  </custom>
  <worldbody>
    <geom name="post" type="box" pos="0.3 0 0" size="0.05 0.05 0.1"/>
    <body name="arm" pos="0 0 0">
      <joint name="j1" type="hinge" axis="0 0 1" range="-1.6 1.6"/>
      <geom name="a1" type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
      <body name="b2" pos="0.4 0 0">
        <joint name="j2" type="hinge" axis="0 0 1" range="-1.75 1.75"/>
        <geom name="a2" type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
        <site name="tip" pos="0.4 0 0"/>
      </body>
    </body>
  </worldbody>
  <keyframe>
    <key name="start" qpos="1.0 0.3"/>
    <key name="goal" qpos="-1.0 -0.3"/>
  </keyframe>
</mujoco>
