<!-- A 6-UPS Gough-Stewart platform: six legs, each a universal joint at the base (two
     hinges), a prismatic actuator along the leg and a spherical joint at the platform, closed
     by a site-to-site <connect>. The platform is a free body. Written the usual MuJoCo way:
     one body tree per leg and one for the platform, inertia from geoms and the density of
     aluminium. Used by delta_arc (docs/robots.md). -->
<mujoco model="stewart">
  <compiler angle="radian"/>
  <option timestep="0.0005" integrator="implicitfast"/>

  <default>
    <joint type="hinge"/>
    <geom density="2700" contype="0" conaffinity="0"/>
    <default class="cylinder_lower">
      <geom type="cylinder" size="0.02" rgba="0.4 0.4 0.45 1"/>
    </default>
    <default class="rod_upper">
      <geom type="capsule" size="0.012" rgba="0.75 0.78 0.8 1"/>
    </default>
    <default class="actuator_joint">
      <joint armature="0.01" damping="0"/>
    </default>
  </default>

  <worldbody>
    <geom name="base" type="cylinder" size="0.24 0.01" pos="0 0 -0.012" density="0"
          rgba="0.3 0.3 0.35 1"/>
    <body name="platform" pos="0 0 0.25">
      <freejoint name="platform"/>
      <geom name="platform" type="cylinder" size="0.14 0.01" rgba="0.2 0.45 0.8 1"/>
      <site name="end_effector" pos="0 0 0" size="0.01" rgba="0.9 0.2 0.2 1"/>
      <site name="anchor_1" pos="0.091925333 -0.077134513 0"/>
      <site name="anchor_2" pos="0.091925333 0.077134513 0"/>
      <site name="anchor_3" pos="0.020837781 0.11817693 0"/>
      <site name="anchor_4" pos="-0.112763114 0.041042417 0"/>
      <site name="anchor_5" pos="-0.112763114 -0.041042417 0"/>
      <site name="anchor_6" pos="0.020837781 -0.11817693 0"/>
    </body>
    <body name="leg_1_lower" pos="0.19562952 -0.041582338 0" quat="0.978727576 0.066533789 -0.194076242 0">
      <joint name="leg_1_u1" axis="1 0 0"/>
      <joint name="leg_1_u2" axis="0 1 0"/>
      <geom class="cylinder_lower" fromto="0 0 0 0 0 0.16"/>
      <body name="leg_1_upper">
        <joint name="leg_1" type="slide" axis="0 0 1" class="actuator_joint"/>
        <geom class="rod_upper" fromto="0 0 0.12 0 0 0.272980797"/>
        <site name="leg_1_end" pos="0 0 0.272980797"/>
      </body>
    </body>
    <body name="leg_2_lower" pos="0.19562952 0.041582338 0" quat="0.978727576 -0.066533789 -0.194076242 0">
      <joint name="leg_2_u1" axis="1 0 0"/>
      <joint name="leg_2_u2" axis="0 1 0"/>
      <geom class="cylinder_lower" fromto="0 0 0 0 0 0.16"/>
      <body name="leg_2_upper">
        <joint name="leg_2" type="slide" axis="0 0 1" class="actuator_joint"/>
        <geom class="rod_upper" fromto="0 0 0.12 0 0 0.272980797"/>
        <site name="leg_2_end" pos="0 0 0.272980797"/>
      </body>
    </body>
    <body name="leg_3_lower" pos="-0.061803399 0.190211303 0" quat="0.978727576 0.134808061 0.154658072 0">
      <joint name="leg_3_u1" axis="1 0 0"/>
      <joint name="leg_3_u2" axis="0 1 0"/>
      <geom class="cylinder_lower" fromto="0 0 0 0 0 0.16"/>
      <body name="leg_3_upper">
        <joint name="leg_3" type="slide" axis="0 0 1" class="actuator_joint"/>
        <geom class="rod_upper" fromto="0 0 0.12 0 0 0.272980797"/>
        <site name="leg_3_end" pos="0 0 0.272980797"/>
      </body>
    </body>
    <body name="leg_4_lower" pos="-0.133826121 0.148628965 0" quat="0.978727576 0.20134185 0.039418169 0">
      <joint name="leg_4_u1" axis="1 0 0"/>
      <joint name="leg_4_u2" axis="0 1 0"/>
      <geom class="cylinder_lower" fromto="0 0 0 0 0 0.16"/>
      <body name="leg_4_upper">
        <joint name="leg_4" type="slide" axis="0 0 1" class="actuator_joint"/>
        <geom class="rod_upper" fromto="0 0 0.12 0 0 0.272980797"/>
        <site name="leg_4_end" pos="0 0 0.272980797"/>
      </body>
    </body>
    <body name="leg_5_lower" pos="-0.133826121 -0.148628965 0" quat="0.978727576 -0.20134185 0.039418169 0">
      <joint name="leg_5_u1" axis="1 0 0"/>
      <joint name="leg_5_u2" axis="0 1 0"/>
      <geom class="cylinder_lower" fromto="0 0 0 0 0 0.16"/>
      <body name="leg_5_upper">
        <joint name="leg_5" type="slide" axis="0 0 1" class="actuator_joint"/>
        <geom class="rod_upper" fromto="0 0 0.12 0 0 0.272980797"/>
        <site name="leg_5_end" pos="0 0 0.272980797"/>
      </body>
    </body>
    <body name="leg_6_lower" pos="-0.061803399 -0.190211303 0" quat="0.978727576 -0.134808061 0.154658072 0">
      <joint name="leg_6_u1" axis="1 0 0"/>
      <joint name="leg_6_u2" axis="0 1 0"/>
      <geom class="cylinder_lower" fromto="0 0 0 0 0 0.16"/>
      <body name="leg_6_upper">
        <joint name="leg_6" type="slide" axis="0 0 1" class="actuator_joint"/>
        <geom class="rod_upper" fromto="0 0 0.12 0 0 0.272980797"/>
        <site name="leg_6_end" pos="0 0 0.272980797"/>
      </body>
    </body>
  </worldbody>

  <equality>
    <connect name="leg_1_top" site1="leg_1_end" site2="anchor_1"/>
    <connect name="leg_2_top" site1="leg_2_end" site2="anchor_2"/>
    <connect name="leg_3_top" site1="leg_3_end" site2="anchor_3"/>
    <connect name="leg_4_top" site1="leg_4_end" site2="anchor_4"/>
    <connect name="leg_5_top" site1="leg_5_end" site2="anchor_5"/>
    <connect name="leg_6_top" site1="leg_6_end" site2="anchor_6"/>
  </equality>

  <actuator>
    <motor name="motor_1" joint="leg_1"/>
    <motor name="motor_2" joint="leg_2"/>
    <motor name="motor_3" joint="leg_3"/>
    <motor name="motor_4" joint="leg_4"/>
    <motor name="motor_5" joint="leg_5"/>
    <motor name="motor_6" joint="leg_6"/>
  </actuator>

  <keyframe>
    <!-- Legs at their neutral length, platform level 0.25 m above the base. -->
    <key name="home" qpos="0 0 0.25 1 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
