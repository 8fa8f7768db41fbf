<!-- A hand-written rotary (Furuta) pendulum: an arm on a vertical, actuated hinge and an
     unactuated, unlimited pole hinged at its tip, upright at q = 0. Nothing stops the pole
     from falling and spinning: only a bound on its angle tells a fallen pole. Used by
     tests/test_outside.py. -->
<mujoco model="rotary_pendulum">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="RK4"/>
  <worldbody>
    <body name="arm" pos="0 0 0.5">
      <joint name="arm_hinge" type="hinge" axis="0 0 1" damping="0.01"/>
      <geom name="arm" type="capsule" fromto="0 0 0 0.2 0 0" size="0.01" mass="0.1"/>
      <body name="pole" pos="0.2 0 0">
        <joint name="pole_hinge" type="hinge" axis="1 0 0" damping="0.0005"/>
        <geom name="pole" type="capsule" fromto="0 0 0 0 0 0.3" size="0.008" mass="0.05"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="arm_motor" joint="arm_hinge" gear="1" ctrlrange="-0.5 0.5"/>
  </actuator>
</mujoco>
