<!-- A planar five-bar linkage in the vertical x-z plane: two motors at the base drive two
     proximal links; two distal links meet at the tip, where a site-to-site <connect> closes the
     loop. Written the usual MuJoCo way: one body tree per arm, inertia from capsule geoms and
     the density of aluminium, hinge axes along y. Used by delta_arc (docs/robots.md). -->
<mujoco model="five_bar">
  <compiler angle="radian"/>
  <option timestep="0.0005" integrator="implicitfast"/>

  <default>
    <joint type="hinge" axis="0 1 0"/>
    <geom type="capsule" size="0.01" density="2700" contype="0" conaffinity="0"/>
    <default class="motor_joint">
      <joint armature="0.0001"/>
    </default>
  </default>

  <worldbody>
    <geom name="base" type="box" size="0.09 0.02 0.015" pos="0 0 0.025" density="0"
          rgba="0.4 0.4 0.45 1"/>
    <body name="proximal_left" pos="-0.05 0 0">
      <joint name="shoulder_left" class="motor_joint"/>
      <geom fromto="0 0 0 0 0 -0.1" rgba="0.85 0.45 0.1 1"/>
      <body name="distal_left" pos="0 0 -0.1">
        <joint name="elbow_left"/>
        <geom fromto="0 0 0 0 0 -0.15" size="0.008" rgba="0.75 0.78 0.8 1"/>
        <site name="tip_left" pos="0 0 -0.15"/>
        <site name="end_effector" pos="0 0 -0.15" size="0.012" rgba="0.2 0.45 0.8 1"/>
      </body>
    </body>
    <body name="proximal_right" pos="0.05 0 0">
      <joint name="shoulder_right" class="motor_joint"/>
      <geom fromto="0 0 0 0 0 -0.1" rgba="0.85 0.45 0.1 1"/>
      <body name="distal_right" pos="0 0 -0.1">
        <joint name="elbow_right"/>
        <geom fromto="0 0 0 0 0 -0.15" size="0.008" rgba="0.75 0.78 0.8 1"/>
        <site name="tip_right" pos="0 0 -0.15"/>
      </body>
    </body>
  </worldbody>

  <equality>
    <connect name="tip" site1="tip_left" site2="tip_right"/>
  </equality>

  <actuator>
    <motor name="motor_left" joint="shoulder_left"/>
    <motor name="motor_right" joint="shoulder_right"/>
  </actuator>

  <keyframe>
    <!-- Elbows out, tip at (0, 0, -0.17) m. -->
    <key name="home" qpos="0.722255 -1.607471 -0.722255 1.607471"/>
  </keyframe>
</mujoco>
