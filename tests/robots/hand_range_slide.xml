<!-- A 1 kg block on a horizontal slide (no gravity along it) whose range, 0.5 to 1.5 m,
     does not hold 0: the state's offset, the start and the range checks are computed by
     hand from it. Tests substitute the range and the timestep. Used by
     tests/test_onboarding_figures.py. -->
<mujoco model="hand_range_slide">
  <compiler angle="radian"/>
  <option timestep="0.002"/>
  <worldbody>
    <body name="block" pos="0 0 1">
      <joint name="x" type="slide" axis="1 0 0" range="0.5 1.5" damping="1"/>
      <geom type="box" size="0.1 0.1 0.1" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="x" gear="1" ctrlrange="-10 10"/>
  </actuator>
</mujoco>
