<!-- A 1 kg block on a vertical slide, Euler at one step per Te = 0.01 s, no damping: the
     local model is A = [[1, h], [0, 1]], B = [h^2, h] by hand, and an unheld weight
     m g accelerates it at -g. Tests substitute a tiny gravity to put the closed loop's
     offset just below or above check's negligible share of the settle band. Used by
     tests/test_onboarding_figures.py. -->
<mujoco model="hand_gravity_slide">
  <compiler angle="radian"/>
  <option timestep="0.01" integrator="Euler" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="block" pos="0 0 1">
      <joint name="z" type="slide" axis="0 0 1"/>
      <geom type="box" size="0.1 0.1 0.1" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="z" gear="1" ctrlrange="-10 10"/>
  </actuator>
</mujoco>
