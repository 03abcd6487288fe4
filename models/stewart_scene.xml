<!-- The Stewart platform (stewart.xml) with a floor, a light and two cameras. -->
<mujoco model="stewart_scene">
  <include file="stewart.xml"/>
  <statistic center="0 0 0.15" extent="0.6"/>
  <visual>
    <global offwidth="1920" offheight="1080" azimuth="120" elevation="-20"/>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>
  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512"
             height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"
              reflectance="0.2"/>
  </asset>
  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" pos="0 0 -0.025" material="groundplane"
          contype="0" conaffinity="0"/>
    <camera name="overview" pos="0.8 -0.8 0.6" xyaxes="0.707 0.707 0 -0.35 0.35 0.868" fovy="40"/>
    <camera name="side" pos="0 -1.0 0.15" xyaxes="1 0 0 0 0 1" fovy="40"/>
  </worldbody>
</mujoco>
