<!-- The five-bar (five_bar.xml) with a floor, a light and a camera facing its plane. -->
<mujoco model="five_bar_scene">
  <include file="five_bar.xml"/>
  <statistic center="0 0 -0.12" extent="0.4"/>
  <visual>
    <global offwidth="1920" offheight="1080" azimuth="90" elevation="-10"/>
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
    <light pos="0 -1 1" dir="0 1 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" pos="0 0 -0.32" material="groundplane"
          contype="0" conaffinity="0"/>
    <camera name="front" pos="0 -0.75 -0.12" xyaxes="1 0 0 0 0 1" fovy="40"/>
  </worldbody>
</mujoco>
