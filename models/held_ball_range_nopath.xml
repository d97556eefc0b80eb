<!-- One planar manipulator of two arms holding a small ball at its tip (a work-piece held at
     one point), its base joint limited to +-1.6 rad, a post on the +x axis: as in
     planar_2arm_range_nopath, the first arm cannot sweep past the post from +1.0 rad to -1.0 rad,
     and the way round the back leaves the range. The obstacles alone let it carry the ball (the
     obstacle-only plan of allow-arm-contacts); inside the ranges there is no way, which the
     product graph over the tip tower inside the ranges proves (exit 3). Hand-written. -->
<mujoco model="held_ball_range_nopath">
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
    <body name="ball" pos="0 0 0">
      <freejoint name="ball_free"/>
      <geom name="ball_geom" type="sphere" size="0.04"/>
      <site name="ball_g" pos="0 0 0" size="0.01"/>
    </body>
  </worldbody>
  <contact>
    <exclude body1="ball" body2="b2"/>
  </contact>
  <equality>
    <connect name="grasp" site1="tip" site2="ball_g"/>
  </equality>
  <keyframe>
    <key name="start" qpos="1.0 0.3 0.323120454 0.722011668 0 1 0 0 0"/>
    <key name="goal" qpos="-1.0 -0.3 0.323120454 -0.722011668 0 1 0 0 0"/>
  </keyframe>
</mujoco>
