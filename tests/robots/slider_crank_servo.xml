<mujoco model="slider-crank servo">
  <!-- MuJoCo's slider-crank transmission driving a crank through a position servo: the
       setpoint is the slider-crank's length, not the crank's angle -->
  <option timestep="0.002" gravity="0 0 0"/>
  <worldbody>
    <site name="slider" pos="0.3 0.4 0" size="0.01"/>
    <body name="crank" pos="0 0 0">
      <joint name="crank" type="hinge" axis="0 0 1" damping="0.2"/>
      <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.02" mass="0.5"/>
      <site name="pin" pos="0.2 0 0" size="0.01"/>
    </body>
  </worldbody>
  <actuator>
    <position name="rod" cranksite="pin" slidersite="slider" cranklength="0.5" kp="20"
              ctrlrange="0.2 0.8"/>
  </actuator>
</mujoco>
