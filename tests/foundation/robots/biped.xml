<mujoco model="test_biped">
  <!-- A small two-legged robot for the robot-generic tests: a box pelvis and two legs of
       thigh, shin and foot; bodies and geoms only (the config adds the 6 hinges). -->
  <option gravity="0 0 -9.81"/>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1" rgba="0.8 0.8 0.8 1"/>
    <body name="pelvis" pos="0 0 0.5">
      <freejoint name="root"/>
      <geom type="box" size="0.08 0.12 0.05" mass="3"/>
      <body name="left_thigh" pos="0 0.07 -0.05">
        <geom type="capsule" fromto="0 0 0 0 0 -0.18" size="0.03" mass="0.8"/>
        <body name="left_shin" pos="0 0 -0.2">
          <geom type="capsule" fromto="0 0 0 0 0 -0.18" size="0.025" mass="0.5"/>
          <body name="left_foot" pos="0 0 -0.2">
            <geom type="box" pos="0.03 0 -0.015" size="0.07 0.04 0.015" mass="0.2"/>
          </body>
        </body>
      </body>
      <body name="right_thigh" pos="0 -0.07 -0.05">
        <geom type="capsule" fromto="0 0 0 0 0 -0.18" size="0.03" mass="0.8"/>
        <body name="right_shin" pos="0 0 -0.2">
          <geom type="capsule" fromto="0 0 0 0 0 -0.18" size="0.025" mass="0.5"/>
          <body name="right_foot" pos="0 0 -0.2">
            <geom type="box" pos="0.03 0 -0.015" size="0.07 0.04 0.015" mass="0.2"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
