<!--
  The DeepMimic humanoid of the InsActor paper: 13 bodies, z up, x forward, y to the left.
  Geometry and masses (45 kg in all) follow pybullet_data/humanoid/humanoid.urdf at scale 0.25.
  Bodies and geoms only: the 28 actuated hinges, their limits and PD actuators come from the
  robot config (humanoid.toml), which insactor.sim.model adds when it builds the model.
  Links collide with the floor and with thrown objects, not with each other.
-->
<mujoco model="deepmimic_humanoid">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option integrator="implicitfast"/>
  <visual>
    <global offwidth="1280" offheight="720"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
  </visual>
  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.55 0.7 0.85" rgb2="0.15 0.2 0.3" width="32" height="512"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.25 0.3 0.35" rgb2="0.35 0.4 0.45" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
    <material name="skin" rgba="0.8 0.6 0.45 1"/>
    <material name="cloth" rgba="0.25 0.45 0.75 1"/>
  </asset>
  <default>
    <geom contype="1" conaffinity="0" condim="3" friction="1 0.005 0.0001" material="cloth"/>
  </default>
  <worldbody>
    <light pos="0 0 6" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="50 50 0.1" contype="0" conaffinity="1" material="grid"/>
    <body name="pelvis" pos="0 0 0.9">
      <freejoint name="root"/>
      <camera name="track" mode="trackcom" pos="0 -4.0 0.6" xyaxes="1 0 0 0 0.15 1"/>
      <geom name="pelvis" type="sphere" size="0.09" pos="0 0 0.07" mass="6"/>
      <body name="chest" pos="0 0 0.2361">
        <geom name="chest" type="sphere" size="0.11" pos="0 0 0.12" mass="14"/>
        <body name="head" pos="0 0 0.2239">
          <geom name="head" type="sphere" size="0.1025" pos="0 0 0.175" mass="2" material="skin"/>
        </body>
        <body name="right_upper_arm" pos="-0.02405 -0.18311 0.2435">
          <geom name="right_upper_arm" type="capsule" fromto="0 0 -0.05 0 0 -0.23" size="0.045" mass="1.5"/>
          <body name="right_forearm" pos="0 0 -0.2748">
            <geom name="right_forearm" type="capsule" fromto="0 0 -0.0525 0 0 -0.1875" size="0.04" mass="1" material="skin"/>
            <geom name="right_hand" type="sphere" size="0.04" pos="0 0 -0.2589" mass="0.5" material="skin"/>
          </body>
        </body>
        <body name="left_upper_arm" pos="-0.02405 0.18311 0.2435">
          <geom name="left_upper_arm" type="capsule" fromto="0 0 -0.05 0 0 -0.23" size="0.045" mass="1.5"/>
          <body name="left_forearm" pos="0 0 -0.2748">
            <geom name="left_forearm" type="capsule" fromto="0 0 -0.0525 0 0 -0.1875" size="0.04" mass="1" material="skin"/>
            <geom name="left_hand" type="sphere" size="0.04" pos="0 0 -0.2589" mass="0.5" material="skin"/>
          </body>
        </body>
      </body>
      <body name="right_thigh" pos="0 -0.0849 0">
        <geom name="right_thigh" type="capsule" fromto="0 0 -0.06 0 0 -0.36" size="0.055" mass="4.5"/>
        <body name="right_shin" pos="0 0 -0.4215">
          <geom name="right_shin" type="capsule" fromto="0 0 -0.045 0 0 -0.355" size="0.05" mass="3"/>
          <body name="right_foot" pos="0 0 -0.4099">
            <geom name="right_foot" type="box" size="0.0885 0.045 0.0275" pos="0.045 0 -0.0225" mass="1"/>
          </body>
        </body>
      </body>
      <body name="left_thigh" pos="0 0.0849 0">
        <geom name="left_thigh" type="capsule" fromto="0 0 -0.06 0 0 -0.36" size="0.055" mass="4.5"/>
        <body name="left_shin" pos="0 0 -0.4215">
          <geom name="left_shin" type="capsule" fromto="0 0 -0.045 0 0 -0.355" size="0.05" mass="3"/>
          <body name="left_foot" pos="0 0 -0.4099">
            <geom name="left_foot" type="box" size="0.0885 0.045 0.0275" pos="0.045 0 -0.0225" mass="1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
