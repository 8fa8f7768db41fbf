<!-- A cart on a slide with a motor, and beside it a free ball that nothing touches, in no
     gravity: what a push on the ball does is its momentum change alone (tests of
     disturbances). -->
<mujoco model="slide_ball">
  <option timestep="0.002" gravity="0 0 0" integrator="RK4"/>
  <worldbody>
    <body name="cart">
      <joint name="slide" type="slide" axis="1 0 0" range="-2 2" limited="true" damping="0.5"/>
      <geom type="box" size="0.1 0.1 0.05" mass="1" contype="0" conaffinity="0"/>
    </body>
    <body name="ball" pos="0 1 0">
      <freejoint name="ball_free"/>
      <geom type="sphere" size="0.05" mass="2" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="slide" gear="1" ctrlrange="-20 20" ctrllimited="true"/>
  </actuator>
</mujoco>
