<!-- The paper's cart-pole (models/cartpole: M = 8 kg, m = 2 kg, l = 0.5 m) on a rail of
     +-1 m (the slider's range, with MuJoCo's joint-limit constraint) and a motor limited
     to +-300 N (ctrlrange). For the 4-state scenario scenarios/cartpole4.toml: the cart's
     position and velocity are in the state, so the controller can keep it off the stops. -->
<mujoco model="cartpole_rail">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="RK4" gravity="0 0 -9.8">
    <flag contact="disable" energy="enable"/>
  </option>

  <default>
    <joint damping="0" armature="0" frictionloss="0"/>
    <geom contype="0" conaffinity="0"/>
  </default>

  <worldbody>
    <light name="key" pos="0 -2 4" dir="0 0.4 -1" directional="true"/>
    <geom name="floor" type="plane" size="4 2 0.1" rgba="0.25 0.3 0.35 1"/>
    <geom name="rail" type="capsule" fromto="-1.25 0 0.5 1.25 0 0.5" size="0.015" rgba="0.6 0.6 0.6 1"/>
    <geom name="stop_left" type="box" pos="-1.25 0 0.6" size="0.02 0.1 0.1" rgba="0.7 0.2 0.2 1"/>
    <geom name="stop_right" type="box" pos="1.25 0 0.6" size="0.02 0.1 0.1" rgba="0.7 0.2 0.2 1"/>
    <camera name="side" pos="0 -4 1.2" xyaxes="1 0 0 0 0.2 1"/>
    <body name="cart" pos="0 0 0.6">
      <joint name="cart_slide" type="slide" axis="1 0 0" range="-1 1"/>
      <inertial pos="0 0 0" mass="8" diaginertia="0.1 0.1 0.1"/>
      <geom name="cart_box" type="box" size="0.25 0.15 0.1" rgba="0.35 0.45 0.65 1"/>
      <body name="pole" pos="0 0 0">
        <joint name="pole_hinge" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0.5" mass="2" diaginertia="0.16666666666666666 0.16666666666666666 1e-6"/>
        <geom name="pole_rod" type="capsule" fromto="0 0 0 0 0 1" size="0.03" rgba="0.85 0.55 0.2 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="cart_force" joint="cart_slide" gear="1" ctrlrange="-300 300"/>
  </actuator>
</mujoco>
