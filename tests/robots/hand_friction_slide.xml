<!-- A 2 kg block on a vertical slide under gravity, with frictionloss 30 N (more than its
     19.62 N weight: the true plant holds it stuck, the smooth local model lets it fall
     freely). No damping, no armature, Euler at 0.002 s: one Te = 0.01 s of free fall is
     q = -g h^2 N (N + 1) / 2, v = -g h N by hand. Used by tests/test_onboarding_figures.py. -->
<mujoco model="hand_friction_slide">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="Euler"/>
  <worldbody>
    <body name="block" pos="0 0 1">
      <joint name="z" type="slide" axis="0 0 1" frictionloss="30"/>
      <geom type="box" size="0.1 0.1 0.1" mass="2" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="z" gear="1" ctrlrange="-100 100"/>
  </actuator>
</mujoco>
