<!-- A horizontal 1 kg point mass 0.5 m out on a hinge (gravity torque m g l = 4.905 N m,
     positive about the hinge's axis 0 -1 0) driven by a motor of gear 2 whose forcerange
     +-2 caps the joint torque at 4 N m: no input holds it, 0.905 N m is left over. Used
     by tests/test_onboarding_figures.py. -->
<mujoco model="hand_capped_hinge">
  <compiler angle="radian"/>
  <option timestep="0.002"/>
  <worldbody>
    <body name="arm" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 -1 0" damping="0.5"/>
      <inertial pos="0.5 0 0" mass="1" diaginertia="0.001 0.001 0.001"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="drive" joint="hinge" gear="2" ctrlrange="-10 10" forcerange="-2 2"/>
  </actuator>
</mujoco>
