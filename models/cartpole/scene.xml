<!-- Scene for the cart-pole: floor, rail, light and cameras around cartpole.xml. -->
<mujoco model="cartpole scene">
  <include file="cartpole.xml"/>
  <visual>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6" specular="0 0 0"/>
    <global offwidth="1920" offheight="1080"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.45 0.6 0.8" rgb2="0.05 0.07 0.1" width="256" height="1536"/>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512" rgb1="0.2 0.25 0.3" rgb2="0.3 0.35 0.4"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>
  <worldbody>
    <light name="key" pos="0 -2 4" dir="0 0.4 -1" directional="true"/>
    <!-- backdrop: a plain wall behind the model (cheaper than the skybox on llvmpipe) -->
    <geom name="backdrop" type="plane" pos="0 6 5" zaxis="0 -1 0" size="60 20 0.1" rgba="0.42 0.52 0.64 1"/>
    <geom name="floor" type="plane" size="20 5 0.1" material="grid"/>
    <geom name="rail" type="capsule" fromto="-20 0 0.5 20 0 0.5" size="0.015" rgba="0.6 0.6 0.6 1"/>
    <camera name="side" pos="0 -4 1.2" xyaxes="1 0 0 0 0.2 1"/>
    <camera name="track" mode="trackcom" pos="0 -4 1.2" xyaxes="1 0 0 0 0.2 1"/>
  </worldbody>
</mujoco>
